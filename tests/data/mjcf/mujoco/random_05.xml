<mujoco model="m37">
<!-- Random model from generate.py (seed 21, m0037.xml); reference values from reference.py. -->
<compiler angle="radian" inertiafromgeom="true"/>
<default>
<joint damping="0.23"  />
<default class="c1">
<default class="c2">
<joint damping="0.04146"  type="slide"/>
<default class="c3">
</default>
</default>
<default class="c4">
<geom density="530.7" size="0.2716 0.1082 0.1999" zaxis="-0.2368 0.2674 -0.07898"/>
<site axisangle="-0.651 0.2122 0.5767 2.306"/>
<default class="c5">
<joint damping="0.4697" armature="0.03573" />
<site />
</default>
</default>
</default>
<default class="c6">
<site />
</default>
</default>
<worldbody>
<geom type="plane" size="1 1 0.1"/>
<body name="b1" pos="-0.8155 0.4753 -0.9431" quat="-0.5331 0.3885 0.4774 0.4141">
<geom type="cylinder" size="0.1139 0.08755 0.3622" density="0" rgba="1 0 0 1" contype="0" conaffinity="0"/>
<joint name="j1" axis="-0.1141 -0.3465 0.2382" pos="0.06167 0.5322 0.3157" range="-55.25 13.75" springref="1.058" stiffness="1.016" armature="1.39" class="c6"/>
<geom type="cylinder" size="0.24 0.1662 0.3553" zaxis="0.8257 0.4211 -0.01997" density="2499" group="1"/>
<geom type="box" fromto="-0.6745 -0.8385 0.9485 0.2257 0.1305 0.1154" size="0.08947" mass="1.388" group="7"/>
<body name="b2" pos="-0.7793 0.8204 -0.7401">
<inertial pos="-0.4662 -0.9104 0.8513" mass="1.348" diaginertia="0.5538 0.5877 0.1738" />
<site name="s1" pos="0.9345 -0.0469 -0.2559"/>
<joint name="j2" type="hinge" axis="-0.831 -0.1701 -0.9963" pos="0.8386 0.4578 -0.4139" ref="0.8121" damping="0.7394" armature="1.829"/>
<geom type="cylinder" size="0.08193 0.2511 0.05792" axisangle="-0.4949 -0.4018 -0.5437 1.864" mass="0"/>
<geom size="0.3985 0.2527 0.3222" pos="-0.7864 -0.148 0.4185" density="693.6" group="1"/>
<site name="s2" pos="-0.583 0.6286 -0.9188" zaxis="-0.9894 0.5607 0.7647"/>
<body name="b3" pos="-0.2259 -0.2227 -0.3168">
<site name="s3" pos="0.459 0.2754 -0.9811" euler="-0.6432 -1.775 2.111" class="main"/>
<inertial pos="-0.6665 -0.6828 -0.1398" mass="1.241" diaginertia="0.764 0.9888 1.289" euler="1.362 -0.5073 -1.388"/>
<geom type="sphere" size="0.2913 0.1486 0.07535" pos="-0.21 -0.4671 0.8977" quat="0.2081 -0.3934 -0.2593 -0.386" group="3"/>
<joint name="j3" type="slide" pos="0.06671 -0.1697 -0.5817" limited="auto" springref="0.6649" armature="0.04406"/>
<site name="s4" pos="0.5486 -0.05613 0.6728" class="c2"/>
<body name="b4" pos="-0.5787 -0.05087 -0.7025" euler="-2.406 -1.465 -2.241">
<geom type="box" size="0.05635 0.3578 0.2332" pos="0.7704 -0.5389 0.2769" mass="0"/>
<site name="s5" pos="-0.06943 -0.6399 -0.0615" zaxis="0.08743 -0.004321 3.564e-07" class="c5"/>
<joint name="j4" type="hinge" pos="0.9239 0.002763 0.9545" limited="false" springref="0.7155" damping="0.7779"/>
<body name="b5" pos="-0.04335 0.111 -0.4347">
<inertial pos="-0.09665 0.6096 -0.9281" mass="0.8867" fullinertia="2.546 2.703 2.681 -0.1918 0.08367 -0.2711"/>
<geom type="ellipsoid" size="0.1531 0.3941 0.2003" mass="0.6664"/>
</body>
</body>
</body>
<body name="b6" pos="0.2603 0.526 0.8238" axisangle="0.1154 -0.6617 -0.006275 -0.5658">
<inertial pos="-0.01888 0.6176 0.03167" mass="1.541" fullinertia="2.867 2.322 2.568 -0.06373 0.06979 0.1648"/>
<geom size="0.07824 0.3949 0.2526" pos="0.02762 -0.911 -0.7767" zaxis="0.5472 -0.2156 0.2684" density="2216"/>
<joint name="j6" type="slide" ref="0.7858" springref="1.099" armature="1.979" class="c5"/>
<joint name="j5" type="slide" axis="0.484 -0.02232 -0.896" damping="1.332"/>
</body>
</body>
</body>
<body name="b7" pos="0.7416 0.9374 0.6553">
<joint name="j7" axis="-0.005351 -0.6374 -0.683" pos="0.2554 0.5061 0.1131" limited="true" range="-81.91 78.09" ref="1.409" damping="0.55" stiffness="1.499" armature="1.526"/>
<site name="s6" type="box" fromto="0.8328 -0.7975 -0.6397 0.6552 -0.4029 -0.3197"/>
<inertial pos="0.9936 0.7898 -0.7879" mass="0.7719" diaginertia="0.3976 0.7682 0.7197" quat="-0.1794 0.2254 -0.06851 -0.04115"/>
<joint name="j8" axis="-0.129 0.4167 0.7869" limited="auto" range="-60.55 10.04" springref="1.617"/>
<geom type="ellipsoid" fromto="-0.8185 0.8175 -0.6311 -0.8894 -0.6153 0.201" size="0.264"/>
</body>
</worldbody>
<actuator>
<motor joint="j3"    class="c5"/>
<motor jointinparent="j4"  ctrlrange="-2 2" ctrllimited="true" />
</actuator>
</mujoco>
