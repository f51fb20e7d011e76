<mujoco model="m76">
<!-- Random model from generate.py (seed 21, m0076.xml); reference values from reference.py. -->
<compiler angle="degree" eulerseq="Zxy"/>
<default>
<default class="c1">
<geom   />
<default class="c2">
<joint damping="0.6568" armature="0.0748" />
<geom  size="0.1424 0.1925 0.1332" xyaxes="0.9439 0.5811 -0.907 0.3583 -0.7989 0.1835"/>
<site xyaxes="-0.3452 0.5209 -0.2044 -0.3503 -0.8731 0.1152"/>
<position gear="1.546" ctrlrange="-1 0.5386"/>
<default class="c3">
<joint damping="0.8241" armature="0.0912" type="slide"/>
<geom density="775.5" size="0.1971 0.1483 0.06947" />
</default>
</default>
</default>
</default>
<worldbody>
<body name="b1" childclass="main">
<geom type="sphere" size="0.08459 0.2249 0.3253" pos="-0.9226 0.4349 0.3323" axisangle="0.4665 -0.8444 -0.3171 155.9" class="c1"/>
<inertial pos="0.1039 -0.04648 -0.7639" mass="2.955" fullinertia="2.123 2.209 2.355 0.2138 0.272 -0.06564"/>
<site name="s1" pos="-0.5696 -0.2152 0.8971" class="c3"/>
<site name="s2"/>
<geom type="capsule" fromto="0.3909 0.7394 -0.4321 -0.9978 0.8088 0.2305" size="0.2596" class="main"/>
<body name="b2" pos="0.6761 0.1412 0.4431">
<joint name="j1" type="hinge" axis="-0.967 0.9438 0.7518"/>
<geom type="cylinder" size="0.1416 0.08648 0.3918" pos="0.5225 -0.7805 0.7216" quat="0.2808 0.1561 -0.3615 -0.1639" density="2446"/>
</body>
</body>
<body name="b3" axisangle="0.8087 0.7055 0.7773 120">
<joint name="j2" type="hinge" axis="0.6219 0.5016 0.7184" pos="0.06209 0.6455 0.2355" limited="true" range="-55.7 56.43" armature="1.066" class="main"/>
<inertial pos="0.761 -0.9838 0.4282" mass="0.7858" fullinertia="2.163 2.765 2.967 -0.1104 -0.2225 -0.2645"/>
<geom type="box" fromto="-0.4075 -0.7586 0.13 0.1326 -0.5347 0.3784" size="0.05059" group="2" rgba="1 0 0 1" contype="0" conaffinity="0"/>
<body name="b4" pos="0.2288 0.2431 -0.6093" zaxis="0.02772 0.3031 -0.703">
<inertial pos="0.4611 -0.7272 0.3103" mass="1.227" diaginertia="0.5592 0.785 0.6241" zaxis="-0.4931 0.03818 -0.5999"/>
<joint name="j3" axis="0.1647 -0.577 -0.5846" limited="false" range="-63.38 55.04" ref="1.567"/>
<site name="s3" type="capsule" fromto="0.6193 0.4515 0.5915 -0.4823 0.08249 0.4589" class="main"/>
<geom type="capsule" fromto="0.5559 0.3381 0.9142 0.702 0.3697 -0.5856" size="0.2076" mass="0.1705"/>
<body name="b5" pos="-0.8812 0.3037 0.2457">
<site name="s4"/>
<site name="s5" type="cylinder" fromto="0.06908 -0.5465 -0.387 0.6498 -0.1841 -0.5625"/>
<inertial pos="0.1688 0.09821 -0.3751" mass="0.3011" diaginertia="0.9929 0.5084 1.221" zaxis="0.06435 0.4971 -0.8359"/>
<geom type="ellipsoid" fromto="0.914 0.7263 -0.5387 -0.4206 0.4876 -0.4818" size="0.252" density="2561"/>
</body>
</body>
</body>
</worldbody>
<worldbody>
<site name="ws2" euler="1 2 3"/>
<body name="b6" pos="-0.4828 -0.3303 0.8789">
<site name="s6" pos="0.5786 -0.193 -0.07876" euler="-13.3 174.2 166.8" class="c1"/>
<site name="s7" quat="-0.2338 0.6474 0.2793 -0.7968" class="c3"/>
<geom type="ellipsoid" size="0.1458 0.1203 0.3775" quat="0.9119 -0.6455 -0.3131 0.599" mass="2.685"/>
<body name="b7">
<geom type="cylinder" size="0.3853 0.2942 0.09524" density="0" group="6"/>
<joint name="j4" type="slide" limited="false" range="-61.62 59.91" armature="0.6111"/>
<geom type="cylinder" fromto="0.8881 0.0265 0.5582 -0.2495 -0.142 0.5021" size="0.06703" density="485.7" class="c1"/>
<body name="b8" xyaxes="0.3747 0.9174 -0.2952 0.3509 -0.1283 -0.5108">
<geom type="ellipsoid" fromto="-0.6692 -0.1956 -0.7685 -0.3794 -0.5362 -0.1607" size="0.1942" density="0"/>
<inertial pos="0.04515 0.6371 0.326" mass="1.313" fullinertia="2.2 2.924 2.402 -0.03945 0.1424 -0.1219"/>
</body>
</body>
</body>
</worldbody>
<actuator>
<motor jointinparent="j1"   ctrllimited="false" />
<motor joint="j3" gear="0.9699"   />
<motor jointinparent="j4"    class="c1"/>
</actuator>
</mujoco>
