<mujoco model="m146">
<!-- Random model from generate.py (seed 21, m0146.xml); reference values from reference.py. -->
<compiler angle="degree"/>
<default>
<site />
</default>
<worldbody>
<geom type="plane" size="1 1 0.1"/>
<body name="b1" pos="-0.1945 0.4688 0.7741" xyaxes="0.1729 0.2458 -0.3676 0.4987 0.8453 -0.941" childclass="main">
<joint name="j1" axis="-0.7049 -0.8836 0.4364" pos="0.8653 0.002697 -0.03735" limited="auto" range="-20.9 76.83" ref="0.8188"/>
<geom type="capsule" fromto="0.5293 -0.1918 -0.8988 -0.4457 -0.09261 0.8392" size="0.2115"/>
<geom type="box" fromto="-0.5028 -0.6824 -0.6163 0.2092 0.5614 -0.6797" size="0.2668" density="970.9" group="4" class="main"/>
<geom type="capsule" size="0.1831 0.3102 0.1451" pos="0.08074 0.2264 -0.8223" mass="1.752"/>
<inertial pos="-0.8296 0.8247 -0.1326" mass="2.019" fullinertia="2.39 2.634 2.915 0.2319 0.2867 -0.1772"/>
</body>
<body name="b2" euler="49.46 63.3 -33">
<geom type="ellipsoid" size="0.2631 0.3253 0.259" pos="-0.9928 0.06282 -0.06058" density="1885" class="main"/>
<site name="s2" pos="0.7216 -0.9088 -0.7895" zaxis="-0.7155 0.6999 0.3074"/>
<site name="s1" type="capsule" fromto="0.8522 0.4516 -0.672 0.8454 0.4837 0.5305"/>
<inertial pos="-0.4386 0.4559 0.198" mass="0.2475" fullinertia="2.879 2.471 2.634 -0.2518 -0.1561 -0.08247"/>
<geom size="0.05733 0.09454 0.2187" pos="0.8953 -0.0531 0.8241" xyaxes="0.2856 0.8622 0.5984 -0.6645 -0.9199 0.9156"/>
<joint name="j3" type="hinge" axis="-0.7033 0.713 -0.08083" limited="false" range="-3.258 23.87" damping="1.3" armature="1.75"/>
<joint name="j2" type="hinge" axis="0.05865 -0.5381 0.5132" limited="false" range="-29.86 26.95" stiffness="1.593" class="main"/>
<body name="b3" pos="0.2195 0.8856 0.6318" axisangle="0.2742 -0.06168 -0.3029 -158.8">
<geom type="sphere" size="0.09775 0.1146 0.2639" pos="-0.4711 0.05454 0.4085" zaxis="-0.8553 -0.9594 -0.6175" density="0" rgba="1 0 0 1" contype="0" conaffinity="0"/>
<geom type="capsule" size="0.1182 0.1175 0.3654" pos="0.8372 -0.8414 0.4273"/>
<geom type="sphere" size="0.3171 0.3226 0.1786" pos="-0.9723 0.7747 -0.008816" group="0" rgba="1 0 0 1" contype="0" conaffinity="0"/>
<body name="b4" pos="-0.9962 0.4101 0.8068">
<geom type="cylinder" size="0.3311 0.3841 0.3895" pos="0.265 -0.7585 -0.1904" axisangle="-0.05817 -0.7289 0.9782 -103.3" density="0" class="main"/>
<inertial pos="0.1861 0.6265 -0.153" mass="1.232" fullinertia="2.915 2.474 2.373 -0.1366 -0.2175 -0.2188"/>
<site name="s3" euler="69.28 -149.5 -171.7"/>
<geom type="box" size="0.1097 0.2955 0.0876" pos="-0.4746 -0.3414 -0.4556" mass="0"/>
<geom type="ellipsoid" size="0.1017 0.1567 0.2741" pos="-0.561 -0.5005 0.4099" euler="-116.8 -36.63 -33.52"/>
</body>
</body>
</body>
<site name="ws" pos="1 2 3"/>
</worldbody>
<actuator>
<motor joint="j1" gear="1.957" ctrlrange="-2 2"  class="main"/>
<motor joint="j2"  ctrlrange="-2 2"  class="main"/>
<motor jointinparent="j3"  ctrlrange="-2 2"  class="main"/>
</actuator>
</mujoco>
