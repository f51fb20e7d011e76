<mujoco model="m3">
<!-- Random model from generate.py (seed 21, m0003.xml); reference values from reference.py. -->
<compiler angle="degree"/>
<default>
<geom density="919.8" size="0.2011 0.1758 0.2743" />
</default>
<worldbody>
<body name="b1" pos="0.5071 0.6192 0.2866" euler="173.2 -114.4 69.52" childclass="main">
<joint name="j2" type="hinge" axis="-0.8883 -0.6899 -0.8978" limited="auto" range="-23.71 44.28" stiffness="0.9742" class="main"/>
<joint name="j1" type="slide" limited="true" range="-79.33 35.13" ref="0.2463" damping="0.5655" armature="0.1305"/>
<geom type="box" fromto="-0.5469 -0.319 0.4353 -0.9025 -0.033 0.1578" size="0.2618" group="1"/>
<site name="s1" zaxis="-0.4716 0.1101 0.1028"/>
<site name="s2" pos="0.6386 -0.301 0.8098"/>
<geom type="cylinder" size="0.2616 0.06052 0.3716" pos="-0.8721 0.2305 -0.5596" quat="0.2077 0.7523 -0.5027 0.4149" density="2037" class="main"/>
<body name="b2" pos="0.1952 -0.4534 0.1547" zaxis="0.773 0.1227 -0.1085" childclass="main">
<site name="s3" type="box" fromto="-0.09174 -0.5887 -0.002045 0.3108 -0.2844 0.09638"/>
<inertial pos="-0.1028 -0.5783 0.5364" mass="1.61" diaginertia="0.6666 0.4193 0.3046" />
<joint name="j3" axis="0.7176 0.6724 0.8361" limited="false" springref="0.8219" stiffness="1.881"/>
<site name="s4" pos="0.7427 -0.8215 0.8658"/>
<geom size="0.1811 0.2604 0.2712" pos="0.9331 0.8851 0.8039" euler="80.57 -178.9 57.18" mass="0" group="1"/>
</body>
</body>
<body name="b3" pos="-0.8377 -0.8771 0.1933">
<geom type="sphere" size="0.1509 0.178 0.3916" axisangle="-0.6558 0.8722 -0.5794 100.8" density="2386"/>
<geom type="cylinder" size="0.1647 0.1471 0.1745" xyaxes="-0.5934 -0.4201 0.7796 0.5112 0.7434 -0.1731" density="1265" class="main"/>
<joint name="j4" axis="-0.899 0.9186 0.2885" limited="true" range="-13.83 83.68"/>
<body name="b4" pos="0.5474 0.582 0.8264">
<geom size="0.07802 0.3106 0.08262" pos="-0.7219 0.6355 -0.9057" xyaxes="-0.6042 -0.8604 0.5434 -0.5617 -0.2059 -0.2486"/>
<geom type="capsule" size="0.3271 0.208 0.3463" quat="-0.3578 0.2479 0.686 0.4542" density="2635"/>
<joint name="j5" type="slide" axis="0.5197 -0.9549 0.8117" pos="-0.3864 0.4597 -0.01373" armature="1.133" class="main"/>
<geom type="cylinder" size="0.2185 0.3983 0.2718" zaxis="-0.7456 -0.006138 0.3507" density="0"/>
<body name="b5" pos="0.3733 -0.1603 -0.3438">
<geom type="ellipsoid" size="0.2733 0.1308 0.1405" pos="-0.9745 0.9674 0.9124" class="main"/>
<geom type="box" size="0.05798 0.2845 0.3461" pos="0.07037 -0.6937 0.008972" mass="0"/>
<geom type="ellipsoid" size="0.2897 0.2252 0.09304" pos="-0.5196 0.1135 0.01666" density="1641" class="main"/>
<inertial pos="-0.4098 -0.06872 -0.08082" mass="1.978" diaginertia="0.2574 0.3562 0.2694" euler="10.93 -38.76 -18.03"/>
<joint name="j6" type="slide" axis="0.9288 -0.9564 -0.08543" pos="0.6743 0.9737 0.2786" limited="auto" damping="1.439" stiffness="0.5371" armature="1.021"/>
<body name="b6" pos="-0.4716 -0.6147 0.4011" quat="-0.2856 -0.9261 -0.689 0.675">
<geom type="box" size="0.2867 0.3794 0.279" pos="0.9703 0.9363 0.2768" quat="0.8994 0.1637 0.8956 0.08535" class="main"/>
<site name="s5" pos="-0.9096 -0.4299 -0.05222"/>
</body>
</body>
</body>
</body>
</worldbody>
<actuator>
<motor joint="j1"  ctrlrange="-2 2"  />
<motor joint="j2"    />
<motor joint="j4"   ctrllimited="false" class="main"/>
<motor joint="j5" gear="0.5411" ctrlrange="-2 2"  class="main"/>
<motor joint="j6"    class="main"/>
</actuator>
</mujoco>
