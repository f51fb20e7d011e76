<mujoco model="m130">
<!-- Random model from generate.py (seed 21, m0130.xml); reference values from reference.py. -->
<compiler angle="degree"/>
<default>
<joint damping="0.5153" armature="0.08394" />
<geom density="1541" size="0.286 0.2971 0.1219" />
<site />
<motor gear="2.073" ctrlrange="-1 2.921"/>
<default class="c1">
<geom   quat="-0.07924 0.6209 -0.8181 0.5316"/>
<default class="c2">
<joint damping="0.6838" armature="0.06299" />
<geom  size="0.2665 0.2462 0.2227" />
<default class="c3">
<joint damping="0.2295" armature="0.03889" type="slide"/>
</default>
<default class="c4">
<joint damping="0.2346"  />
</default>
</default>
</default>
<default class="c5">
<geom  size="0.1285 0.05232 0.06956" />
<default class="c6">
<site />
<default class="c7">
<joint damping="0.8941"  type="slide"/>
<geom  size="0.07642 0.1072 0.2672" />
</default>
</default>
<default class="c8">
<joint damping="0.8015" armature="0.07714" />
<position gear="1.711" ctrlrange="-1 0.6295"/>
</default>
</default>
</default>
<worldbody>
<geom type="plane" size="1 1 0.1"/>
<body name="b1" pos="-0.5576 -0.3953 0.9336" childclass="c6">
<site name="s1"/>
<joint name="j1" type="hinge" limited="false" stiffness="0.7747" class="c3"/>
<joint name="j2" type="slide" limited="false"/>
<inertial pos="-0.3536 -0.9797 0.4254" mass="2.371" fullinertia="2.735 2.714 2.512 0.148 -0.134 0.1009"/>
<geom type="cylinder" size="0.09442 0.05104 0.3903" axisangle="-0.6618 0.4395 -0.1154 -160.2" rgba="1 0 0 1" contype="0" conaffinity="0"/>
<body name="b2" xyaxes="-0.4637 -0.9963 -0.7288 -0.7585 -0.338 -0.612">
<geom type="capsule" size="0.1667 0.1108 0.2675" pos="0.7657 -0.4921 -0.2091" xyaxes="0.1894 0.9219 -0.08912 -0.6628 -0.07271 -0.3572" mass="0"/>
<geom type="cylinder" size="0.2394 0.2595 0.1375" pos="0.6965 -0.2337 -0.548"/>
<joint name="j3" type="hinge" axis="0.707 0.8883 -0.8958" stiffness="1.039" class="main"/>
<inertial pos="-0.7454 0.59 -0.8873" mass="0.8513" fullinertia="2.61 2.929 2.627 -0.04891 -0.08456 0.1332"/>
<joint name="j4" type="hinge" axis="-0.3387 -0.975 0.9269" limited="false" springref="0.4252" damping="1.91" armature="0.2811"/>
<body name="b3" pos="0.4129 -0.9251 0.8824" zaxis="0.4931 -0.1245 0.8883">
<geom type="cylinder" size="0.3771 0.2708 0.1807" density="1577" group="5" rgba="1 0 0 1" contype="0" conaffinity="0"/>
<geom type="box" fromto="-0.2903 0.2659 -0.4218 0.2882 0.6492 -0.3822" size="0.09535" density="0" class="c4"/>
<joint name="j5" type="slide" limited="auto" range="-53.77 83.2" springref="1.8" stiffness="0.9502" armature="1.769" class="c8"/>
<body name="b4" pos="0.9602 -0.9749 0.1669" axisangle="-0.173 0.08633 -0.7833 -28.39">
<inertial pos="-0.7495 -0.2121 0.5756" mass="2.142" diaginertia="0.9614 0.7627 0.8802" />
<geom type="ellipsoid" fromto="0.5042 0.9272 -0.5179 0.2988 -0.09431 0.7885" size="0.2405" mass="2.176"/>
<site name="s2" pos="0.8085 -0.8982 0.8297" xyaxes="-0.9816 0.0002417 -0.4123 0.125 -0.3306 0.6862"/>
</body>
</body>
</body>
</body>
<body name="b5">
<inertial pos="-0.3262 0.7912 0.2923" mass="1.473" fullinertia="2.375 2.727 2.645 -0.2334 0.1753 -0.02595"/>
<site name="s4" class="c2"/>
<site name="s3" type="ellipsoid" fromto="0.2926 0.4207 0.9504 -0.362 0.02787 0.5504"/>
<geom type="ellipsoid" size="0.3391 0.3547 0.2459" pos="-0.3849 -0.7434 -0.8174" mass="0"/>
</body>
</worldbody>
<actuator>
<motor joint="j1"  ctrlrange="-2 2"  />
<motor joint="j5" gear="2.444" ctrlrange="-2 2"  class="c5"/>
</actuator>
</mujoco>
