<mujoco model="m9">
<!-- Random model from generate.py (seed 21, m0009.xml); reference values from reference.py. -->
<compiler angle="degree"/>
<default>
<site euler="69.48 94.79 -135.2"/>
<velocity gear="0.8686" />
<default class="c1">
<joint damping="0.1794" armature="0.01902" />
<site />
</default>
<default class="c2">
<default class="c3">
<joint damping="0.8993"  type="slide"/>
<general gear="2.964" ctrlrange="-1 0.7075"/>
</default>
</default>
</default>
<worldbody>
<body name="b1" pos="-0.322 0.9895 -0.2229">
<geom type="capsule" fromto="0.697 -0.8135 -0.1098 -0.6998 0.0845 -0.04259" size="0.1564" mass="0.8975" group="0"/>
<site name="s1" pos="-0.403 -0.2182 0.9557"/>
<geom type="ellipsoid" size="0.359 0.2843 0.3018" quat="-0.511 0.5567 -0.5989 0.3454"/>
<joint name="j1" axis="-0.4427 0.09991 -0.3706" pos="-0.3673 -0.8928 -0.6049" range="-29 84.1" springref="1.342"/>
</body>
<body name="b2">
<geom type="sphere" size="0.2909 0.2328 0.1448"/>
<geom type="capsule" size="0.3051 0.1742 0.07319" group="2" class="main"/>
<site name="s3" pos="-0.1206 0.733 -0.3191" class="c1"/>
<geom size="0.2388 0.2489 0.2856" pos="0.8556 -0.6043 -0.8781" axisangle="-0.119 -0.5009 0.5325 -90.94"/>
<site name="s2" pos="0.06125 -0.678 -0.1488"/>
<body name="b3" pos="-0.4955 0.6052 0.3375">
<geom type="sphere" size="0.1741 0.2378 0.1769" pos="0.6389 0.5969 0.2496" mass="0" class="c2"/>
<geom size="0.1508 0.09872 0.1257" pos="0.9161 -0.6987 0.08146" xyaxes="-0.002689 -0.8189 -0.5734 0.8873 0.3043 0.196" mass="2.842" class="c2" rgba="1 0 0 1" contype="0" conaffinity="0"/>
<joint name="j2" type="hinge" pos="-0.91 0.4528 -0.3257" limited="true" range="-47.97 14.07" ref="1.63" springref="1.429" damping="0.6777"/>
<geom type="ellipsoid" size="0.2419 0.3788 0.3648" rgba="1 0 0 1" contype="0" conaffinity="0"/>
<body name="b4" pos="-0.6139 -0.7069 0.8355" quat="-0.3681 -0.2462 0.6986 0.4805">
<joint name="j3" type="hinge" axis="-0.777 -0.577 -0.9898" ref="0.1212"/>
<site name="s4" pos="-0.8116 0.9495 0.6936" axisangle="-0.7597 -0.4404 -0.8086 -152.9"/>
<geom type="capsule" fromto="-0.7852 -0.7232 -0.392 -0.6987 -0.9792 -0.07376" size="0.1198" density="1414" class="main"/>
<geom type="ellipsoid" size="0.3124 0.06116 0.3889" pos="0.6376 -0.7982 -0.03953" density="0" rgba="1 0 0 1" contype="0" conaffinity="0"/>
<inertial pos="-0.4493 -0.4806 0.202" mass="2.279" fullinertia="2.404 2.834 2.506 0.02283 -0.1369 -0.02729"/>
<geom type="cylinder" size="0.3715 0.08642 0.1957" group="4"/>
</body>
</body>
</body>
</worldbody>
<actuator>
<motor jointinparent="j1" gear="3.148"   />
<motor joint="j3" gear="2.337"   />
</actuator>
</mujoco>
