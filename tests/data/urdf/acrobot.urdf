<?xml version="1.0"?>
<!-- The acrobot of acrobot.xml (a copy of /work/shared/models/acrobot.xml) as a URDF: two 1 m
     links of 1 kg hanging from a fixed pivot, hinged about y. The URDF loader drives both joints;
     the MJCF drives only the elbow, so compare generalized forces, not controls. -->
<robot name="acrobot">
  <link name="world"/>
  <link name="upper">
    <inertial>
      <origin xyz="0 0 -0.5"/>
      <mass value="1"/>
      <inertia ixx="0.0833" ixy="0" ixz="0" iyy="0.0833" iyz="0" izz="0.001"/>
    </inertial>
  </link>
  <link name="lower">
    <inertial>
      <origin xyz="0 0 -0.5"/>
      <mass value="1"/>
      <inertia ixx="0.0833" ixy="0" ixz="0" iyy="0.0833" iyz="0" izz="0.001"/>
    </inertial>
  </link>
  <link name="tip"/>
  <joint name="shoulder" type="continuous">
    <parent link="world"/>
    <child link="upper"/>
    <axis xyz="0 1 0"/>
  </joint>
  <joint name="elbow" type="continuous">
    <parent link="upper"/>
    <child link="lower"/>
    <origin xyz="0 0 -1"/>
    <axis xyz="0 1 0"/>
  </joint>
  <joint name="tip_weld" type="fixed">
    <parent link="lower"/>
    <child link="tip"/>
    <origin xyz="0 0 -1"/>
  </joint>
</robot>
