<mujoco model="m17">
<!-- Random model from generate.py (seed 21, m0017.xml); reference values from reference.py. -->
<compiler angle="degree" eulerseq="Xyy" inertiafromgeom="true"/>
<default>
<geom density="1466"  />
<site />
<default class="c1">
<geom   zaxis="0.08179 -0.04791 -0.3026"/>
<motor gear="4.326" />
<default class="c2">
<joint damping="0.6567" armature="0.02632" type="slide"/>
<geom  size="0.2923 0.2223 0.2581" axisangle="0.7505 -0.9873 -0.3312 -85.85"/>
<default class="c3">
<motor gear="2.025" />
</default>
</default>
<default class="c4">
<joint damping="0.2931" armature="0.0002345" />
<geom   />
</default>
</default>
</default>
<worldbody>
<body name="b1" pos="-0.7504 -0.8657 -0.7845" axisangle="-0.8914 -0.2814 -0.7166 39.79">
<geom type="capsule" size="0.2607 0.3354 0.3757" quat="-0.8638 0.7122 0.6757 -0.8994"/>
<inertial pos="-0.03436 -0.8678 0.238" mass="0.605" diaginertia="0.2049 0.5877 0.5424" quat="-0.403 -0.2806 -0.8859 -0.6103"/>
<joint name="j1" axis="0.4575 0.275 -0.2414" limited="false" springref="0.1248" damping="1.811" class="c3"/>
</body>
<body name="b2" pos="-0.5698 -0.4638 0.3795">
<geom type="ellipsoid" size="0.06132 0.1767 0.1909" pos="-0.3688 -0.4882 -0.06297" xyaxes="0.8944 0.5252 0.3279 0.6692 -0.3642 0.7438" density="663.7"/>
<site name="s1"/>
<inertial pos="-0.7357 0.1661 -0.4574" mass="1.362" fullinertia="2.964 2.648 2.788 -0.01755 0.03221 0.2999"/>
<site name="s2" axisangle="0.4818 -0.4567 -0.1925 -104.4"/>
<body name="b3" pos="0.1295 0.3913 -0.8121" axisangle="-0.5013 -0.2878 0.9623 -18.26">
<geom type="box" size="0.09738 0.1826 0.3966" pos="0.7109 -0.697 0.7541" axisangle="-0.6262 -0.5555 0.8585 37.17"/>
<joint name="j2" type="hinge" axis="0.1688 -0.7851 -0.9481" pos="0.8199 -0.9011 -0.716" limited="auto" armature="0.9151"/>
<inertial pos="-0.7976 0.8185 -0.6516" mass="1.497" diaginertia="0.6581 0.9653 1.535" quat="0.7334 -0.1399 0.301 -0.2383"/>
<geom type="box" size="0.3933 0.3832 0.08705" pos="0.1101 0.9362 0.7791" mass="0" group="3" class="c1"/>
<body name="b4" pos="-0.1151 -0.2789 -0.7062" childclass="c3">
<geom type="cylinder" fromto="-0.2788 -0.2399 0.8818 0.979 0.5417 0.6509" size="0.1713"/>
<inertial pos="-0.6673 -0.4498 -0.03183" mass="2.7" fullinertia="2.648 2.542 2.336 0.2431 0.2898 -0.2721"/>
<joint name="j3" type="hinge" axis="-0.6522 -0.2383 0.8571" limited="auto" springref="1.451" damping="1.118"/>
<geom type="capsule" size="0.1879 0.1825 0.3956" pos="-0.2646 0.862 0.8139" xyaxes="-0.4244 -0.326 0.6678 0.1675 0.875 0.1322" rgba="1 0 0 1" contype="0" conaffinity="0"/>
<geom type="sphere" size="0.3467 0.2643 0.3918" pos="0.6228 -0.3303 0.9922" zaxis="-0.4188 -0.3498 -0.8002" mass="2.624" class="main"/>
</body>
</body>
</body>
<site name="ws" pos="1 2 3"/>
</worldbody>
<option timestep="0.00149" gravity="0.1184 -8.252 4.63"><flag gravity="disable"/></option>
<actuator>
<motor joint="j1" gear="1.848" ctrlrange="-2 2"  />
<motor joint="j2" gear="1.31"   />
<motor jointinparent="j3" gear="1.082"   />
</actuator>
</mujoco>
