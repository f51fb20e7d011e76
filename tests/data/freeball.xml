<mujoco model="freeball">
  <option gravity="0.3 -0.2 -9.81"/>
  <worldbody>
    <body name="torso" pos="0.1 -0.2 1.0" quat="0.9 0.1 0.2 -0.3">
      <freejoint name="root"/>
      <inertial pos="0.05 0.02 -0.03" mass="3.0" fullinertia="0.3 0.25 0.2 0.01 -0.02 0.03"/>
      <site name="head" pos="0.1 0.2 0.3"/>
      <body name="arm" pos="0.2 0.1 0.0" quat="0.8 0.3 -0.1 0.2">
        <joint name="shoulder" type="ball" pos="0.02 -0.01 0.03" damping="0.4" armature="0.05"/>
        <inertial pos="0.1 0.0 0.02" mass="1.2" diaginertia="0.02 0.03 0.04"/>
        <site name="elbow_site" pos="0.2 0.05 -0.01"/>
        <body name="forearm" pos="0.25 0 0">
          <joint name="elbow" axis="0.3 1 0.1" damping="0.2" stiffness="1.5" springref="10"/>
          <joint name="wrist_slide" type="slide" axis="1 0.2 0"/>
          <inertial pos="0.1 0.02 0.0" mass="0.7" diaginertia="0.01 0.012 0.008"/>
          <site name="hand" pos="0.2 0 0.01"/>
        </body>
      </body>
      <body name="leg" pos="0 0 -0.3">
        <joint name="hip" axis="1 0 0"/>
        <inertial pos="0 0 -0.2" mass="2.0" diaginertia="0.05 0.05 0.01"/>
        <site name="foot" pos="0 0.05 -0.4"/>
      </body>
    </body>
  </worldbody>
</mujoco>
