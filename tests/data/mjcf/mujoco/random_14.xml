<mujoco model="m205">
<!-- Random model from generate.py (seed 21, m0205.xml); reference values from reference.py. -->
<compiler angle="radian" eulerseq="xzZ"/>
<default>
<joint damping="0.2437" armature="0.006499" type="slide"/>
<default class="c1">
<joint damping="0.5664" armature="0.04861" type="slide"/>
<site zaxis="0.3353 -0.9359 0.3521"/>
</default>
<default class="c2">
<joint damping="0.1182" armature="0.08408" />
<geom density="459.2"  xyaxes="0.2111 -0.8379 0.3484 -0.5415 -0.3669 0.1006"/>
<site quat="-0.5988 0.3305 0.5905 -0.7792"/>
<position gear="2.448" />
<default class="c3">
<joint damping="0.4174" armature="0.07667" />
<geom  size="0.2267 0.07399 0.2361" />
<site />
<velocity gear="4.876" />
<default class="c4">
<joint damping="0.4042"  type="slide"/>
<geom density="473.4" size="0.0686 0.05404 0.292" />
</default>
</default>
</default>
</default>
<worldbody>
<body name="b1" pos="-0.5788 -0.483 -0.2289" euler="0.343 2.39 -2.178">
<inertial pos="-0.2778 -0.415 0.9829" mass="1.174" fullinertia="2.994 2.624 2.344 0.2285 0.0693 -0.1473"/>
<joint name="j1" axis="0.02421 0.4394 -0.6327" pos="0.657 -0.2805 -0.4853" limited="true" range="-85.82 11.99"/>
<geom size="0.1727 0.0677 0.1145" pos="-0.3182 -0.392 0.1127"/>
</body>
</worldbody>
<worldbody>
<site name="ws2" euler="1 2 3"/>
<body name="b2">
<joint name="j2" axis="0.6523 0.5849 0.9208" limited="true" range="-57.04 29.61" stiffness="1.245" armature="0.954"/>
<geom type="sphere" size="0.1508 0.09314 0.09256" pos="0.5337 0.09798 -0.3428" density="180.2"/>
<geom type="capsule" size="0.2447 0.2782 0.07284" pos="0.6588 0.2915 0.9776" xyaxes="-0.202 -0.02803 0.3214 0.02628 0.2167 -0.8817" mass="0"/>
<geom type="capsule" size="0.07506 0.3967 0.2159" pos="0.9576 -0.06071 0.8659" xyaxes="-0.2627 -0.2948 0.3751 -0.9854 -0.05675 -0.8197"/>
<body name="b3">
<site name="s1" pos="-0.1037 -0.264 -0.4433" zaxis="-0.1625 0.1703 0.4976"/>
<site name="s2" pos="-0.6028 0.07672 0.03324"/>
<geom size="0.1863 0.2908 0.2571" quat="0.8787 -0.4752 0.3331 0.4902" mass="0"/>
<inertial pos="-0.1942 -0.7031 0.6279" mass="1.083" fullinertia="2.291 2.936 2.892 0.1643 0.1184 -0.1887"/>
<geom type="ellipsoid" size="0.2687 0.1458 0.1203" quat="-0.8577 0.9791 -0.5857 -0.4589"/>
<joint name="j3" type="hinge" axis="-0.08705 -0.6328 -0.5252" limited="false" range="-37.9 57.81" ref="1.949"/>
<body name="b4" pos="0.1144 0.147 0.2756" euler="-0.5504 -2.612 -2.333" childclass="c2">
<joint name="j5" type="hinge" axis="-0.9225 -0.7351 0.1514" pos="0.2422 0.01772 0.4195" limited="true" range="-48.14 10.88" springref="0.2619"/>
<geom type="box" size="0.2502 0.3596 0.3617" pos="-0.02784 -0.8107 0.7419" axisangle="-0.5937 -0.7527 0.5289 -2.257" mass="1.205"/>
<joint name="j4" axis="0.04593 0.9442 0.9309" limited="auto" range="-23.08 2.238" stiffness="0.6772"/>
</body>
</body>
</body>
</worldbody>
<actuator>
<motor joint="j3"    class="main"/>
<motor joint="j4"    />
</actuator>
</mujoco>
