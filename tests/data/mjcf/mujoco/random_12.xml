<mujoco model="m140">
<!-- Random model from generate.py (seed 21, m0140.xml); reference values from reference.py. -->
<compiler angle="radian"/>
<default>
<geom density="945.1"  />
<site />
<velocity gear="2.183" ctrlrange="-1 0.8976"/>
<default class="c1">
<joint damping="0.02843"  />
<geom   />
<default class="c2">
<site />
<general gear="4.432" ctrlrange="-1 1.328"/>
<default class="c3">
</default>
</default>
</default>
<default class="c4">
<joint damping="0.2542" armature="0.01624" />
<geom  size="0.2423 0.1946 0.1248" />
<motor gear="4.95" ctrlrange="-1 2.561"/>
<default class="c5">
<joint damping="0.5707" armature="0.03938" />
<site />
</default>
</default>
</default>
<worldbody>
<body name="b1" pos="0.1274 0.6485 0.5519">
<geom type="capsule" fromto="-0.1762 -0.724 -0.9044 -0.8098 0.04363 0.3452" size="0.2229"/>
<site name="s1" pos="-0.7228 -0.01275 -0.3788" zaxis="0.1995 -0.644 0.3747"/>
<joint name="j1" pos="-0.9888 0.8985 -0.2872" limited="true" range="-17.61 59.56" springref="0.8422"/>
<inertial pos="-0.6705 -0.7846 -0.5223" mass="2.199" diaginertia="0.8981 0.5945 0.9924" zaxis="0.8269 0.02855 -0.5629"/>
<site name="s2" pos="0.05585 -0.8292 -0.5351" class="main"/>
<body name="b2" pos="0.5253 -0.9686 0.3984" childclass="c5">
<geom type="capsule" size="0.3536 0.1221 0.145" pos="-0.6564 0.8621 -0.9186" zaxis="-0.3687 0.702 0.04554"/>
<joint name="j2" pos="0.8367 -0.8819 0.3053" limited="auto" ref="0.3424" springref="1.769" damping="0.8909" armature="1.123"/>
<body name="b3" pos="0.1296 -0.2473 0.3763">
<geom size="0.3997 0.2823 0.1275" xyaxes="-0.8209 0.03069 0.2278 0.1449 -0.01858 0.3712" mass="2.8" group="1" rgba="1 0 0 1" contype="0" conaffinity="0"/>
<geom size="0.2657 0.2062 0.3807" pos="0.4369 0.2728 0.6667" xyaxes="0.5425 -0.4165 -0.05525 -0.1109 0.2814 0.5954" mass="1.544" group="3"/>
<joint name="j3" axis="-0.853 -0.8807 -0.5604" range="-48.79 74.76"/>
<body name="b4" pos="-0.6477 -0.9378 -0.1143">
<joint name="j4" type="slide" axis="-0.6243 0.8866 -0.644" pos="0.9075 0.2507 -0.1344" limited="true" range="-26.37 35.04" ref="0.3289"/>
<geom size="0.3701 0.1566 0.2755" group="1"/>
<site name="s3"/>
</body>
</body>
<body name="b5" pos="0.5967 -0.5224 0.1974">
<geom type="box" size="0.3032 0.05759 0.1765" pos="-0.7994 -0.5689 0.7026" zaxis="0.8846 -0.9839 -0.2491" class="main"/>
<joint name="j5" type="slide" axis="-0.05836 0.03803 0.4853" limited="false" damping="0.7614" stiffness="1.619" armature="0.2039"/>
<inertial pos="-0.8939 -0.3979 0.6084" mass="1.159" fullinertia="2.358 2.698 2.223 0.2421 0.2781 0.2317"/>
</body>
</body>
</body>
<site name="ws" pos="1 2 3"/>
</worldbody>
<worldbody>
<site name="ws2" euler="1 2 3"/>
<body name="b6" pos="0.1198 0.8782 0.8461" xyaxes="0.7955 0.03578 0.1159 -0.1915 -0.7749 0.8238">
<joint name="j6" type="slide" limited="true" range="-68.64 16.4" springref="1.784" damping="1.287" class="c2"/>
<geom type="cylinder" size="0.3041 0.06108 0.1172"/>
<geom type="cylinder" fromto="0.1032 -0.6489 0.7088 -0.2435 -0.6817 0.8284" size="0.1083"/>
<inertial pos="0.6264 0.6035 0.888" mass="0.9265" fullinertia="2.946 2.843 2.425 0.07836 -0.07932 0.08548"/>
<geom type="cylinder" size="0.1882 0.1246 0.2665" density="0" group="1"/>
</body>
</worldbody>
<actuator>
<motor jointinparent="j1" gear="1.149" ctrlrange="-2 2"  />
<motor jointinparent="j3"    class="c2"/>
</actuator>
</mujoco>
