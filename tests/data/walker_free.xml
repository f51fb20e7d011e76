<mujoco model="walker_free">
  <!-- tests/data/walker.xml with its planar root (slides x, z and hinge y) replaced by one
       free joint, and both legs moved onto the x-z plane (hips at y = 0, not +-0.05): every
       body's centre of mass then lies in that plane with principal axes along y, so a motion
       that starts planar stays planar, and the planar walker (whose dynamics in the plane do
       not depend on the legs' y offsets) is its exact twin. tests/contact_manifold.rs solves
       one contact problem with both. -->
  <compiler angle="radian"/>
  <option timestep="0.02" gravity="0 0 -9.81" integrator="Euler"/>
  <worldbody>
    <body name="torso" pos="0 0 1.05">
      <freejoint name="root"/>
      <inertial pos="0 0 0.2" mass="10" diaginertia="0.6 0.6 0.1"/>
      <body name="thigh_r" pos="0 0 0">
        <joint name="hip_r" type="hinge" axis="0 1 0"/>
        <inertial pos="0 0 -0.225" mass="4" diaginertia="0.07 0.07 0.01"/>
        <body name="shin_r" pos="0 0 -0.45">
          <joint name="knee_r" type="hinge" axis="0 1 0"/>
          <inertial pos="0 0 -0.25" mass="3" diaginertia="0.06 0.06 0.005"/>
          <body name="foot_r" pos="0 0 -0.5">
            <joint name="ankle_r" type="hinge" axis="0 1 0"/>
            <inertial pos="0.06 0 -0.05" mass="1" diaginertia="0.003 0.003 0.001"/>
            <site name="heel_r" pos="-0.05 0 -0.1"/>
            <site name="toe_r" pos="0.2 0 -0.1"/>
          </body>
        </body>
      </body>
      <body name="thigh_l" pos="0 0 0">
        <joint name="hip_l" type="hinge" axis="0 1 0"/>
        <inertial pos="0 0 -0.225" mass="4" diaginertia="0.07 0.07 0.01"/>
        <body name="shin_l" pos="0 0 -0.45">
          <joint name="knee_l" type="hinge" axis="0 1 0"/>
          <inertial pos="0 0 -0.25" mass="3" diaginertia="0.06 0.06 0.005"/>
          <body name="foot_l" pos="0 0 -0.5">
            <joint name="ankle_l" type="hinge" axis="0 1 0"/>
            <inertial pos="0.06 0 -0.05" mass="1" diaginertia="0.003 0.003 0.001"/>
            <site name="heel_l" pos="-0.05 0 -0.1"/>
            <site name="toe_l" pos="0.2 0 -0.1"/>
          </body>
        </body>
      </body>
    </body>
  </worldbody>
  <actuator>
    <motor joint="hip_r" gear="1"/><motor joint="knee_r" gear="1"/><motor joint="ankle_r" gear="1"/>
    <motor joint="hip_l" gear="1"/><motor joint="knee_l" gear="1"/><motor joint="ankle_l" gear="1"/>
  </actuator>
</mujoco>
