<mujoco model="m38">
<!-- Random model from generate.py (seed 21, m0038.xml); reference values from reference.py. -->
<compiler angle="degree" eulerseq="XXz" inertiafromgeom="true"/>
<default>
<geom   quat="0.2546 -0.9167 -0.5648 -0.07182"/>
<site />
<general gear="3.602" ctrlrange="-1 1.787"/>
<default class="c1">
<joint damping="0.8664"  />
<geom   />
<site />
<default class="c2">
<joint damping="0.956"  />
<velocity gear="3.188" ctrlrange="-1 1.906"/>
<default class="c3">
<geom  size="0.0979 0.05086 0.1864" />
<site />
<general gear="1.679" ctrlrange="-1 2.499"/>
</default>
<default class="c4">
<joint damping="0.8696" armature="0.001096" type="slide"/>
<general gear="3.384" />
</default>
</default>
</default>
<default class="c5">
<geom   zaxis="0.9018 -0.7195 -0.8344"/>
<motor gear="3.241" />
<default class="c6">
<default class="c7">
<site />
</default>
<default class="c8">
<joint damping="0.7295" armature="0.01591" />
</default>
</default>
</default>
</default>
<worldbody>
<body name="b1" euler="-54.46 -44.53 93.89">
<joint name="j2" type="hinge" axis="-0.5815 0.9755 0.7475" limited="auto" ref="1.839"/>
<site name="s1" pos="-0.9482 -0.473 0.1417"/>
<joint name="j1" pos="0.2004 -0.4631 0.4315" ref="1.148" damping="1.699" stiffness="1.122"/>
<geom type="ellipsoid" size="0.1844 0.3466 0.225" pos="-0.5574 0.5355 0.1342" xyaxes="0.2115 -0.9338 0.8659 0.2267 0.6539 -0.247"/>
<site name="s2" pos="0.2861 -0.7098 0.3165" axisangle="-0.1134 -0.1609 0.4557 138.4"/>
</body>
</worldbody>
<worldbody>
<site name="ws2" euler="1 2 3"/>
<body name="b2" pos="0.3622 -0.7212 0.9141" quat="0.5244 -0.2004 0.6194 0.4909">
<geom type="box" fromto="-0.9973 -0.9545 -0.6914 -0.2958 0.8995 -0.4947" size="0.1672" mass="1.721"/>
<inertial pos="-0.4661 0.9117 -0.8804" mass="0.4698" diaginertia="0.5633 0.475 0.2726" zaxis="-0.7795 -0.8238 -0.5386"/>
<site name="s3"/>
<joint name="j3" type="hinge" axis="-0.2397 0.5718 -0.08595" limited="true" range="-67.92 35.39" damping="1.137" stiffness="0.2967" armature="1.717" class="c3"/>
</body>
</worldbody>
<actuator>
<motor jointinparent="j1"  ctrlrange="-2 2"  class="c4"/>
<motor joint="j2"  ctrlrange="-2 2"  />
</actuator>
</mujoco>
