<mujoco model="m68">
<!-- Random model from generate.py (seed 21, m0068.xml); reference values from reference.py. -->
<compiler angle="radian"/>
<default>
<joint damping="0.5831"  />
</default>
<worldbody>
<body name="b1" pos="-0.7382 0.527 -0.437" euler="-0.308 0.7761 -0.6305">
<joint name="j2" axis="-0.343 -0.1706 -0.2497" pos="0.4142 -0.3549 0.2431" limited="auto" damping="1.368" stiffness="1.262" class="main"/>
<joint name="j1" pos="-0.1415 0.6747 -0.9351" limited="false" ref="1.7" armature="0.895"/>
<inertial pos="-0.5278 0.4061 0.6613" mass="2.976" fullinertia="2.912 2.525 2.75 0.07769 -0.2788 -0.1515"/>
<geom type="sphere" size="0.1572 0.1114 0.1769" pos="-0.7372 -0.8483 -0.3444" xyaxes="0.2457 -0.633 0.1706 0.04353 0.9539 0.5248" density="826.2"/>
</body>
<body name="b2" pos="-0.5994 0.5127 -0.5251" euler="3.06 1.788 -0.2027">
<geom type="cylinder" fromto="0.4193 0.5719 0.913 -0.1002 -0.4058 -0.3179" size="0.1447" mass="2.411" rgba="1 0 0 1" contype="0" conaffinity="0"/>
<site name="s2" axisangle="0.2421 0.532 -0.5594 -0.5463"/>
<geom type="capsule" size="0.3003 0.07468 0.1914" pos="-0.217 0.6917 0.8919"/>
<geom type="ellipsoid" size="0.09245 0.1043 0.1897" pos="-0.01127 -0.3185 0.8393"/>
<site name="s1"/>
<joint name="j3" type="hinge" pos="-0.9357 0.6862 0.3142" limited="true" range="-68.86 54" damping="1.199" armature="0.0675"/>
<body name="b3" pos="-0.8569 0.8964 0.2844">
<joint name="j4" limited="true" range="-2.192 75.92" ref="0.107" stiffness="1.229" class="main"/>
<geom type="cylinder" fromto="0.09578 -0.2255 -0.5115 -0.7023 -0.7689 -0.5954" size="0.2902" density="0" group="3" rgba="1 0 0 1" contype="0" conaffinity="0"/>
<geom type="capsule" fromto="-0.5338 -0.8709 -0.2866 0.4282 0.4917 0.4838" size="0.1265" group="4"/>
<geom type="sphere" size="0.1977 0.1719 0.23" pos="-0.0002497 0.6049 0.7764" zaxis="-0.4279 -0.1129 0.2592" rgba="1 0 0 1" contype="0" conaffinity="0"/>
<body name="b4" pos="0.2707 0.3165 -0.4547">
<geom type="box" size="0.3364 0.09037 0.1923" axisangle="-0.8431 0.7131 -0.5455 2.238"/>
<joint name="j5" axis="0.739 0.9626 -0.4008" limited="false" ref="1.05" stiffness="0.4815" class="main"/>
<site name="s3" euler="0.05315 2.933 1.564" class="main"/>
<site name="s4" type="capsule" fromto="0.1459 -0.9674 -0.03904 0.479 0.3835 0.805"/>
<body name="b5" pos="-0.07261 0.03097 0.226" xyaxes="-0.9224 0.2383 -0.8447 -0.7916 -0.9606 -0.5544">
<joint name="j7" pos="-0.4988 -0.6719 0.2935" limited="auto" range="-42.87 9.122" springref="1.04"/>
<site name="s5" euler="1.391 -1.071 1.262"/>
<inertial pos="-0.9552 0.8006 0.0008851" mass="1.427" diaginertia="0.2279 0.9531 0.9226" />
<geom type="ellipsoid" size="0.2743 0.3462 0.3571" pos="-0.3004 -0.07991 0.284" euler="-2.193 -1.43 2.964" group="5"/>
<geom type="sphere" size="0.05014 0.258 0.1396" pos="-0.06042 0.09145 -0.1345" euler="-3.017 -1.799 2.305"/>
<joint name="j6" type="slide" axis="0.4023 0.3636 0.6148" pos="-0.8081 -0.03239 -0.2687" limited="false" range="-56.58 30.67" damping="0.2597" armature="1.118"/>
<body name="b6" pos="-0.1479 -0.8746 -0.9861" zaxis="0.8284 -0.2707 -0.04407">
<geom type="sphere" size="0.3606 0.3575 0.1353" pos="0.03616 0.8809 -0.1281" quat="-0.6769 0.6007 -0.4765 -0.9184" mass="0" class="main"/>
<geom type="capsule" fromto="-0.5634 0.8702 0.669 -0.343 0.5745 -0.3921" size="0.1638"/>
<site name="s6" pos="-0.9746 0.05938 -0.5522" quat="-0.4503 0.4251 -0.04922 -0.1969" class="main"/>
<site name="s7" pos="-0.5114 -0.9265 -0.9761"/>
<joint name="j8" type="slide" axis="0.7989 -0.7421 -0.4165" limited="true" range="-71.18 16.74" armature="1.856"/>
</body>
<body name="b7" pos="0.67 0.3786 -0.3524" childclass="main">
<geom type="ellipsoid" size="0.1204 0.1478 0.2404" mass="0" group="0"/>
<geom size="0.35 0.1086 0.1003" mass="0"/>
<site name="s8" pos="0.2242 -0.1785 0.2661"/>
</body>
</body>
</body>
</body>
</body>
</worldbody>
<actuator>
<motor jointinparent="j1"    />
<motor jointinparent="j8"    />
</actuator>
</mujoco>
