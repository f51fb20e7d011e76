<mujoco model="m148">
<!-- Random model from generate.py (seed 21, m0148.xml); reference values from reference.py. -->
<compiler eulerseq="xyZ"/>
<default>
<joint damping="0.3764" armature="0.03133" />
<geom density="1419" size="0.2086 0.2995 0.1026" />
<motor gear="3.501" />
</default>
<worldbody>
<geom type="plane" size="1 1 0.1"/>
<body name="b1" pos="0.3118 -0.4928 -0.1241" xyaxes="-0.8934 -0.3421 0.4194 0.5216 0.7295 0.9429">
<geom type="ellipsoid" size="0.1379 0.2825 0.2375" pos="0.4004 -0.2716 0.6893" zaxis="-0.2151 -0.7196 -0.5882" density="0" rgba="1 0 0 1" contype="0" conaffinity="0"/>
<joint name="j1" axis="-0.2317 -0.7512 0.8701" pos="-0.7679 0.8487 0.9373" range="-61.2 83.45" ref="1.332" damping="0.5138"/>
<site name="s2" pos="0.6794 -0.1438 0.3292"/>
<geom type="ellipsoid" size="0.3781 0.1447 0.1453" pos="-0.7763 0.3869 0.08472" axisangle="-0.5049 0.9439 -0.2921 -2.015" density="0" group="0"/>
<site name="s1"/>
<geom type="capsule" size="0.2109 0.3583 0.3499" mass="0.4131" class="main"/>
</body>
<site name="ws" pos="1 2 3"/>
</worldbody>
<worldbody>
<site name="ws2" euler="1 2 3"/>
<body name="b2" pos="0.4058 -0.02256 -0.4875" xyaxes="-0.9871 -0.7568 -0.7136 0.602 -0.5161 0.6004">
<geom type="ellipsoid" size="0.2365 0.2216 0.08907" pos="-0.2191 -0.1431 -0.6996" quat="0.7499 -0.1328 0.9045 -0.1506"/>
<joint name="j2" type="hinge" axis="-0.9333 0.9565 0.2985" limited="true" range="-76.19 31.65" damping="0.8349" armature="1.492"/>
<geom size="0.2324 0.1466 0.3714" pos="-0.2167 -0.4251 0.7773" zaxis="-0.6735 -0.7688 0.2131"/>
<site name="s3" pos="-0.6877 0.6812 -0.5658" xyaxes="0.5103 0.8218 -0.09517 0.5247 0.4719 0.9556"/>
<body name="b3" pos="0.9828 -0.8591 0.2881">
<joint name="j4" type="slide" pos="0.9425 -0.2927 0.06574" range="-82.64 43.88"/>
<joint name="j3" type="hinge" limited="true" range="-31.08 78.83" damping="0.9899" armature="0.2038" class="main"/>
<geom type="ellipsoid" size="0.1878 0.2955 0.2238" mass="0" class="main"/>
<inertial pos="0.229 -0.2267 -0.1749" mass="0.2438" fullinertia="2.38 2.649 2.6 -0.06086 -0.02519 0.04873"/>
</body>
<body name="b4" pos="-0.498 0.6997 -0.8024" xyaxes="0.5902 0.4283 -0.2518 0.5791 0.05783 0.7619">
<geom size="0.3358 0.1002 0.06504" pos="-0.4509 0.4443 -0.069" xyaxes="0.4968 -0.6047 0.4276 -0.04283 0.6157 -0.7264"/>
<geom type="capsule" size="0.1819 0.2442 0.2559" pos="-0.421 -0.7984 -0.02887" quat="0.7738 -0.9324 -0.967 -0.7291"/>
<joint name="j5" limited="auto" range="-41.14 31.91" ref="1.424"/>
<geom type="cylinder" size="0.2865 0.1325 0.3781" pos="-0.8562 0.9642 0.7928" density="0"/>
<body name="b5" pos="0.9903 -0.1537 -0.8595" xyaxes="-0.4655 -0.6068 0.7178 0.4503 0.9166 0.08208" childclass="main">
<site name="s5"/>
<geom type="capsule" size="0.06553 0.3884 0.3408" pos="0.5819 -0.2426 0.1686" axisangle="0.8043 0.8972 0.2943 -1.165"/>
<geom type="ellipsoid" fromto="0.9251 0.9102 0.2033 -0.965 0.04363 -0.6443" size="0.136" group="1"/>
<geom type="capsule" size="0.2377 0.3175 0.3938" pos="0.8174 -0.7501 -0.1334" mass="2.904" class="main"/>
<joint name="j7" type="slide" pos="-0.4043 -0.6613 -0.9059" limited="auto" ref="0.7685" damping="1.69"/>
<site name="s4" pos="-0.2562 0.4051 0.01449"/>
<joint name="j6" type="slide" axis="0.06121 0.0747 -0.6744" damping="0.005657"/>
</body>
</body>
</body>
</worldbody>
<actuator>
<motor jointinparent="j2"  ctrlrange="-2 2" ctrllimited="false" class="main"/>
<motor jointinparent="j4"    />
<motor joint="j5"   ctrllimited="false" class="main"/>
</actuator>
</mujoco>
