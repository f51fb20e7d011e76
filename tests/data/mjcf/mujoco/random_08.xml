<mujoco model="m23">
<!-- Random model from generate.py (seed 21, m0023.xml); reference values from reference.py. -->
<compiler angle="degree"/>
<default>
<joint damping="0.2094"  />
<geom   euler="9.984 -84.51 -155.9"/>
<general gear="4.351" />
</default>
<worldbody>
<body name="b1" pos="-0.4789 0.3583 0.9858" childclass="main">
<joint name="j1" axis="-0.1425 0.2143 -0.2368" pos="-0.2958 0.419 -0.3147" limited="false" armature="0.9441"/>
<site name="s2" type="capsule" fromto="-0.4252 0.6082 0.9052 0.01391 0.4562 -0.7389"/>
<inertial pos="0.06918 0.3527 -0.1591" mass="0.9507" diaginertia="0.4977 0.7698 1.17" euler="130.1 102 26.26"/>
<geom size="0.05619 0.3718 0.3255" pos="-0.4972 0.6589 0.2283" euler="173.5 -24.23 -176.5" density="0"/>
<site name="s1" pos="-0.1193 -0.02843 -0.7415" axisangle="-0.644 -0.128 -0.06309 -77.98" class="main"/>
<body name="b2" pos="-0.1752 -0.661 -0.2097" xyaxes="-0.6177 0.1171 0.009162 0.6323 -0.393 -0.8377" childclass="main">
<geom type="capsule" fromto="0.2269 0.6031 0.2723 0.3537 -0.6109 0.3821" size="0.1118" group="0" rgba="1 0 0 1" contype="0" conaffinity="0"/>
<inertial pos="-0.94 0.8573 -0.9279" mass="1.808" diaginertia="0.5134 0.6056 0.953" euler="165.4 -2.491 -136.8"/>
<geom type="ellipsoid" size="0.3248 0.1675 0.1096" pos="0.8946 0.9067 0.6141" xyaxes="-0.8588 -0.5631 -0.2909 -0.4439 0.8358 0.6853" mass="0" class="main"/>
<site name="s3" pos="0.2706 0.817 0.7261"/>
<joint name="j2" type="hinge" axis="-0.1073 0.3747 -0.3594" ref="1.555" springref="1.788" class="main"/>
</body>
</body>
<site name="ws" pos="1 2 3"/>
</worldbody>
<worldbody>
<site name="ws2" euler="1 2 3"/>
<body name="b3" pos="0.513 -0.9169 -0.6116">
<site name="s4"/>
<geom size="0.2244 0.2179 0.2356" density="0"/>
<geom size="0.3502 0.1485 0.3653" pos="-0.1911 0.7513 0.1793" mass="0.1135"/>
<site name="s5" pos="-0.6162 -0.4836 0.4033"/>
<joint name="j3" pos="-0.08703 0.6712 -0.03334" limited="auto" range="-26.06 32.01" armature="1.064"/>
<body name="b4" pos="0.3265 -0.002665 -0.5951" xyaxes="0.8937 0.7766 -0.7206 -0.8691 0.9937 -0.9665">
<site name="s6" type="box" fromto="-0.4257 -0.08846 -0.3318 -0.1195 0.6251 0.6554"/>
<site name="s7" type="box" fromto="-0.7841 -0.02002 0.6692 0.6017 -0.5128 -0.8538"/>
<geom type="capsule" size="0.283 0.2905 0.09251" pos="0.2818 0.7021 0.3364" xyaxes="-0.6665 0.5709 -0.9573 -0.7693 -0.999 0.4385" density="0" class="main" rgba="1 0 0 1" contype="0" conaffinity="0"/>
<inertial pos="-0.006136 -0.8706 0.8146" mass="1.771" fullinertia="2.267 2.454 2.795 -0.0588 -0.244 0.1775"/>
</body>
</body>
</worldbody>
<actuator>
<motor joint="j3"    />
</actuator>
</mujoco>
