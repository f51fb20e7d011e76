<mujoco model="m107">
<!-- Random model from generate.py (seed 21, m0107.xml); reference values from reference.py. -->
<compiler angle="degree" inertiafromgeom="true"/>
<default>
<geom density="449.8"  />
<motor gear="3.171" ctrlrange="-1 2.74"/>
<default class="c1">
<site xyaxes="0.8753 -0.1408 -0.3566 -0.7057 -0.9426 0.8143"/>
</default>
<default class="c2">
<joint damping="0.5764" armature="0.06949" />
<geom   />
<position gear="3.386" />
<default class="c3">
<joint damping="0.5696" armature="0.08805" type="slide"/>
<general gear="2.969" />
</default>
</default>
</default>
<worldbody>
<body name="b1" pos="0.8946 -0.3794 0.03139" euler="-92.6 134 132">
<joint name="j1" type="slide" axis="-0.3754 0.8396 0.6295" pos="-0.4764 0.465 0.959" limited="true" range="-52.94 3.927" stiffness="0.7865"/>
<joint name="j2" axis="-0.1514 -0.7728 -0.4497" armature="0.4019" class="c1"/>
<geom type="ellipsoid" size="0.3732 0.3681 0.2908" pos="0.4925 0.5719 -0.4662"/>
<body name="b2" zaxis="0.8785 -0.4785 -0.6429">
<geom type="sphere" size="0.1938 0.2793 0.1476" pos="0.3855 0.1813 0.5141" density="188.2" group="5"/>
<geom size="0.2596 0.3785 0.1104" pos="-0.5789 0.8957 -0.119" mass="1.182"/>
<body name="b3" pos="0.8525 0.3501 0.8406" zaxis="0.377 0.6674 -0.4611" childclass="main">
<geom type="capsule" size="0.2436 0.1039 0.2506" pos="0.8259 -0.3049 0.6788" quat="0.3685 0.005401 0.9261 -0.8713"/>
<joint name="j3" type="hinge" axis="-0.9763 0.4455 -0.8092" limited="false" ref="0.2863" springref="1.759" stiffness="0.8542" armature="1.26"/>
</body>
<body name="b4" pos="-0.8899 0.9317 0.6138">
<geom type="ellipsoid" size="0.1376 0.2705 0.286" pos="0.4527 0.006219 0.4869" density="0" class="main"/>
<site name="s1"/>
<body name="b5">
<geom size="0.3838 0.283 0.1996" pos="-0.662 -0.6104 -0.8728"/>
<joint name="j4" type="slide" pos="0.6057 0.6932 0.3841" stiffness="1.027" class="c2"/>
<body name="b6" pos="-0.5028 -0.5669 0.6082">
<geom type="ellipsoid" size="0.3714 0.1921 0.1943" pos="0.3663 0.5345 -0.2118" mass="0"/>
<inertial pos="0.7455 0.1577 0.1105" mass="2.392" fullinertia="2.936 2.463 2.198 -0.2586 0.169 0.1474"/>
<joint name="j6" axis="-0.5937 -0.2041 -0.361" ref="0.6425" springref="0.1602" damping="1.858" stiffness="0.5927" armature="1.434"/>
<joint name="j5" type="hinge" limited="auto" damping="1.639"/>
</body>
<body name="b7" pos="0.9868 0.5109 0.9574" zaxis="-0.9551 0.1838 0.04414">
<geom type="capsule" size="0.3748 0.1649 0.108" axisangle="0.09323 -0.01048 0.1113 73.11" mass="0"/>
<geom type="capsule" size="0.3014 0.2766 0.1715" quat="-0.599 0.7615 0.2515 -0.4059" rgba="1 0 0 1" contype="0" conaffinity="0"/>
<geom type="box" fromto="0.3462 0.1595 0.9966 -0.7236 0.3388 0.476" size="0.2612" density="2499"/>
<site name="s2" type="box" fromto="-0.1138 -0.4544 -0.5402 -0.6058 0.4894 -0.128"/>
<inertial pos="0.5653 0.07808 0.5716" mass="2.095" diaginertia="0.2786 0.973 0.984" xyaxes="0.4758 0.1378 -0.1351 0.0614 -0.05273 0.553"/>
<joint name="j7" type="hinge" axis="0.4823 -0.7583 -0.9495" pos="0.353 -0.1563 -0.3164" limited="true" range="-79.1 20.52"/>
<site name="s3" pos="0.7009 -0.8911 0.7517"/>
</body>
</body>
</body>
</body>
</body>
<site name="ws" pos="1 2 3"/>
</worldbody>
<actuator>
<motor joint="j3"    class="c3"/>
<motor jointinparent="j4"    />
<motor jointinparent="j5" gear="2.6"   />
<motor joint="j6"  ctrlrange="-2 2"  class="c1"/>
</actuator>
</mujoco>
