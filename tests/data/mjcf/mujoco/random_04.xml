<mujoco model="m24">
<!-- Random model from generate.py (seed 21, m0024.xml); reference values from reference.py. -->
<compiler angle="radian" inertiafromgeom="true" inertiagrouprange="2 7"/>
<default>
<site />
<motor gear="4.759" />
<default class="c1">
<joint damping="0.9795"  />
<geom density="658.4"  xyaxes="0.9097 -0.9001 -0.03361 -0.09702 0.9512 0.9883"/>
<default class="c2">
<joint damping="0.8046"  />
<default class="c3">
<site />
</default>
</default>
</default>
</default>
<worldbody>
<body name="b1" pos="-0.7114 0.3886 -0.5942" zaxis="0.8605 -0.07441 0.4954">
<geom type="sphere" size="0.197 0.2284 0.2053" mass="0" class="c3" rgba="1 0 0 1" contype="0" conaffinity="0"/>
<inertial pos="0.1781 0.131 0.9185" mass="0.3426" diaginertia="0.4882 0.3 0.541" xyaxes="0.05323 -0.1628 0.4458 0.4575 0.9065 0.7634"/>
<joint name="j1" type="slide" axis="-0.4719 0.0168 0.5129" limited="false" armature="1.785"/>
<body name="b2" pos="0.1232 -0.7073 -0.2104" xyaxes="0.01378 0.926 0.6624 -0.2 -0.4415 0.7941">
<joint name="j2" limited="auto" class="main"/>
<geom type="capsule" size="0.2269 0.3006 0.1171" pos="-0.03483 0.8151 0.1278" euler="2.672 -0.8738 -1.236"/>
<geom type="box" size="0.2794 0.09006 0.2686" pos="-0.9026 0.1701 0.9003" group="1" class="c3"/>
<body name="b3" pos="-0.6192 0.8288 0.8571" axisangle="-0.05392 0.4454 -0.9656 1.337">
<site name="s1" pos="-0.7666 0.4509 -0.982" axisangle="-0.1262 0.8917 0.6131 1.5"/>
<inertial pos="-0.4514 0.1301 0.9335" mass="1.575" fullinertia="2.584 2.713 2.592 -0.09854 0.09148 0.2893"/>
<site name="s2" pos="0.04054 -0.4626 -0.4373"/>
<geom type="sphere" size="0.218 0.06176 0.09123" pos="-0.5339 -0.7185 -0.845" euler="-0.5323 1.244 0.8271"/>
</body>
<body name="b4">
<geom type="capsule" fromto="-0.709 0.6992 -0.4241 0.3777 -0.8945 0.08424" size="0.2996" group="2" class="c2"/>
<geom size="0.24 0.2827 0.09667" pos="-0.05712 -0.2147 -0.542" density="0" class="main" rgba="1 0 0 1" contype="0" conaffinity="0"/>
<inertial pos="-0.2431 0.07071 -0.5475" mass="2.04" fullinertia="2.184 2.307 2.513 -0.2212 -0.1061 -0.01703"/>
<joint name="j3" axis="0.4184 -0.8059 -0.5279" pos="-0.05853 0.577 -0.05423" limited="true" range="-29.62 33.82" armature="1.343" class="c2"/>
</body>
</body>
</body>
</worldbody>
<option timestep="0.02061" gravity="2.754 -4.484 -6.062"><flag spring="disable"/></option>
<actuator>
<motor joint="j1"    />
<motor joint="j2"  ctrlrange="-2 2"  />
<motor joint="j3"    />
</actuator>
</mujoco>
