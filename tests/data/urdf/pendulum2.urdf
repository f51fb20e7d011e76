<?xml version="1.0"?>
<!-- Double pendulum hanging from a pivot 2 m above the ground, swinging about y.
     Equivalent MJCF:
       <body name="upper" pos="0 0 2">
         <joint name="shoulder" axis="0 1 0" range="-3 3" damping="0.1"/>
         <inertial pos="0 0 -0.5" mass="1" diaginertia="0.0833 0.0833 0.001"/>
         <body name="lower" pos="0 0 -1">
           <joint name="elbow" axis="0 1 0"/>
           <inertial pos="0 0 -0.5" mass="2" diaginertia="0.1 0.1 0.002"/>
         </body>
       </body>
     The lower link's inertia is given in a frame rolled by 90 degrees, so its small moment is
     about the inertial frame's y axis, which is the link's z axis. -->
<robot name="pendulum2">
  <link name="base"/>
  <link name="upper">
    <inertial>
      <origin xyz="0 0 -0.5" rpy="0 0 0"/>
      <mass value="1"/>
      <inertia ixx="0.0833" ixy="0" ixz="0" iyy="0.0833" iyz="0" izz="0.001"/>
    </inertial>
    <visual>
      <origin xyz="0 0 -0.5"/>
      <geometry><cylinder radius="0.02" length="1"/></geometry>
    </visual>
  </link>
  <link name="lower">
    <inertial>
      <origin xyz="0 0 -0.5" rpy="1.5707963267948966 0 0"/>
      <mass value="2"/>
      <inertia ixx="0.1" ixy="0" ixz="0" iyy="0.002" iyz="0" izz="0.1"/>
    </inertial>
  </link>
  <joint name="shoulder" type="revolute">
    <parent link="base"/>
    <child link="upper"/>
    <origin xyz="0 0 2" rpy="0 0 0"/>
    <axis xyz="0 2 0"/>
    <limit lower="-3" upper="3" effort="10" velocity="5"/>
    <dynamics damping="0.1"/>
  </joint>
  <joint name="elbow" type="continuous">
    <parent link="upper"/>
    <child link="lower"/>
    <origin xyz="0 0 -1"/>
    <axis xyz="0 1 0"/>
  </joint>
  <transmission name="shoulder_trans">
    <type>transmission_interface/SimpleTransmission</type>
    <joint name="shoulder"><hardwareInterface>EffortJointInterface</hardwareInterface></joint>
    <actuator name="shoulder_motor"><mechanicalReduction>1</mechanicalReduction></actuator>
  </transmission>
</robot>
