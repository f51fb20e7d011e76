<mujoco model="arm7">
  <!-- tests/data/arm7.xml with every mass off (x1.3 or x0.75, inertias kept): the prior of
       tests/identify_cli.rs, which `dircol identify` corrects from MuJoCo's samples of the true
       arm (tests/data/identify/arm7.json). -->
  <!-- A seven-joint arm in 3D with alternating joint axes, offset centres of mass and
       rotated principal inertia axes (values loosely follow a 7-DOF collaborative arm). -->
  <compiler angle="radian"/>
  <option timestep="0.01" gravity="0 0 -9.81" integrator="Euler"/>
  <worldbody>
    <body name="l1" pos="0 0 0.15">
      <joint name="a1" type="hinge" axis="0 0 1"/>
      <inertial pos="0 -0.03 0.12" quat="0.98 0.1 0.05 0.15" mass="5.2" diaginertia="0.10 0.09 0.02"/>
      <body name="l2" pos="0 0 0.20">
        <joint name="a2" type="hinge" axis="0 1 0"/>
        <inertial pos="0.0003 0.059 0.042" quat="0.95 -0.2 0.1 0.2" mass="3" diaginertia="0.05 0.036 0.018"/>
        <body name="l3" pos="0 0 0.20">
          <joint name="a3" type="hinge" axis="0 0 1"/>
          <inertial pos="0 0.03 0.13" quat="1 0 0 0" mass="3.9" diaginertia="0.08 0.075 0.01"/>
          <body name="l4" pos="0 0 0.20" euler="0.3 0 0">
            <joint name="a4" type="hinge" axis="0 -1 0"/>
            <inertial pos="0 0.067 0.034" quat="0.9 0.3 0.2 -0.1" mass="2.025" diaginertia="0.03 0.029 0.01"/>
            <body name="l5" pos="0 0 0.20">
              <joint name="a5" type="hinge" axis="0 0 1"/>
              <inertial pos="0.0001 0.021 0.076" quat="1 0 0 0" mass="2.21" diaginertia="0.02 0.018 0.005"/>
              <body name="l6" pos="0 0 0.19" euler="0 0.2 0.1">
                <joint name="a6" type="hinge" axis="0 1 0"/>
                <inertial pos="0 0.0006 0.0004" quat="0.97 0.1 -0.2 0.05" mass="1.35" diaginertia="0.005 0.0036 0.0047"/>
                <body name="l7" pos="0 0.08 0.06">
                  <joint name="a7" type="hinge" axis="0 0 1"/>
                  <inertial pos="0 0 0.02" quat="1 0 0 0" mass="0.39" diaginertia="0.001 0.001 0.001"/>
                  <site name="hand" pos="0 0 0.05"/>
                </body>
              </body>
            </body>
          </body>
        </body>
      </body>
    </body>
  </worldbody>
  <actuator>
    <motor joint="a1"/><motor joint="a2"/><motor joint="a3"/><motor joint="a4"/>
    <motor joint="a5"/><motor joint="a6"/><motor joint="a7"/>
  </actuator>
</mujoco>
