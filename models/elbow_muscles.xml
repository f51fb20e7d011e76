<mujoco model="elbow_muscles">
  <!-- An elbow driven by a biceps and a triceps (MuJoCo muscles; written for dircol, issue
       21). The upper arm hangs fixed; the forearm with the hand (1.5 kg, centre of mass 15 cm
       from the elbow) flexes about the elbow, 0 (straight down) to 2.6 rad. A flexor shortens
       as the elbow flexes, so the biceps' gear (its moment arm) is negative and the triceps'
       positive; both pull (their forces are negative). The length ranges are the actuator
       lengths over the joint's range. -->
  <compiler angle="radian"/>
  <option timestep="0.01"/>
  <worldbody>
    <body name="upper_arm" pos="0 0 1.2">
      <geom type="capsule" fromto="0 0 0.3 0 0 0" size="0.04" mass="2"/>
      <body name="forearm" pos="0 0 0">
        <joint name="elbow" type="hinge" axis="0 -1 0" range="0 2.6" damping="0.05"
               armature="0.002"/>
        <inertial pos="0 0 -0.15" mass="1.5" diaginertia="0.012 0.012 0.0015"/>
        <geom type="capsule" fromto="0 0 0 0 0 -0.3" size="0.03" mass="0"/>
        <site name="hand" pos="0 0 -0.3"/>
      </body>
    </body>
  </worldbody>
  <actuator>
    <muscle name="biceps" joint="elbow" gear="-0.035" force="600" lengthrange="-0.091 0"
            ctrlrange="0 1"/>
    <muscle name="triceps" joint="elbow" gear="0.025" force="500" lengthrange="0 0.065"
            ctrlrange="0 1"/>
  </actuator>
</mujoco>
