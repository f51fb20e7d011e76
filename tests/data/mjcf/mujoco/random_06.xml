<mujoco model="m48">
<!-- Random model from generate.py (seed 21, m0048.xml); reference values from reference.py. -->
<compiler angle="radian" eulerseq="XxX"/>
<default>
<joint damping="0.1897"  />
<geom   />
<motor gear="4.522" ctrlrange="-1 2.43"/>
</default>
<worldbody>
<body name="b1" pos="-0.2527 0.1983 -0.5404" quat="-0.06744 -0.1212 0.9101 -0.9656">
<geom type="cylinder" size="0.3452 0.3469 0.3817" pos="0.2688 -0.08734 0.5492" euler="1.061 -0.998 2.232" mass="0" class="main"/>
<geom type="cylinder" fromto="0.5736 0.1116 0.902 -0.6004 -0.4349 -0.506" size="0.1097"/>
<site name="s1" type="ellipsoid" fromto="0.9411 -0.4682 0.2599 -0.7935 -0.4765 -0.3686"/>
<joint name="j1" type="slide" pos="0.6382 -0.4423 -0.3638" limited="auto" range="-11.36 39.92" ref="1.133" armature="0.9375" class="main"/>
<geom type="box" size="0.1573 0.3213 0.2219" pos="-0.9996 -0.4385 0.7559"/>
<body name="b2" pos="-0.2342 0.7152 -0.8888" quat="-0.4116 0.8903 0.3523 -0.7265">
<joint name="j3" limited="auto" range="-56.28 24.59" springref="1.836" stiffness="1.768"/>
<geom type="capsule" fromto="0.8426 -0.4804 -0.9061 -0.6606 -0.998 0.6134" size="0.09443" density="1428" class="main"/>
<inertial pos="-0.4361 0.4663 0.3693" mass="0.6259" diaginertia="0.7058 0.8559 1.523" euler="2.49 0.2081 0.3345"/>
<geom type="box" size="0.233 0.2675 0.3666" pos="-0.1511 0.2589 -0.622" axisangle="-0.4859 -0.01009 -0.9002 1.935" density="0" class="main" rgba="1 0 0 1" contype="0" conaffinity="0"/>
<joint name="j2" type="hinge" range="-49.87 69.85"/>
<site name="s2" pos="-0.6847 -0.2955 0.6007"/>
<body name="b3" pos="0.6157 -0.8745 -0.5246" xyaxes="0.7024 0.3228 0.9664 -0.2106 -0.245 -0.967">
<geom type="capsule" fromto="-0.8938 0.01082 0.6942 0.9821 0.556 0.05882" size="0.2484" mass="0"/>
<joint name="j4" type="slide" limited="auto" ref="0.6397" springref="1.26" damping="1.883" stiffness="0.4842" armature="0.2529" class="main"/>
<inertial pos="0.8767 0.3105 -0.2276" mass="0.7213" diaginertia="0.6156 0.8577 0.4245" />
<geom type="ellipsoid" fromto="-0.5454 -0.8126 -0.8571 0.3789 0.1852 0.1053" size="0.072"/>
<joint name="j5" type="hinge" axis="-0.4484 -0.9892 0.3048" pos="0.5667 -0.1965 0.5697" limited="true" range="-7.153 28.78" ref="0.8978" armature="1.08"/>
<body name="b4">
<geom type="capsule" size="0.3011 0.276 0.09092" pos="0.09946 -0.5494 -0.6532" zaxis="-0.3389 0.9989 -0.312"/>
<joint name="j6" type="slide" axis="-0.9672 0.2644 0.8108" pos="-0.1207 -0.8814 0.2912" limited="true" range="-20.05 17.17"/>
</body>
</body>
</body>
</body>
<body name="b5" pos="0.5721 -0.7641 0.2196" childclass="main">
<geom type="cylinder" size="0.2781 0.3059 0.09469" rgba="1 0 0 1" contype="0" conaffinity="0"/>
<joint name="j7" axis="-0.6544 -0.5364 0.4133" pos="0.04715 -0.4331 -0.9529" range="-13.92 19" springref="0.3088" armature="1.943"/>
<body name="b6" pos="-0.1571 0.9118 -0.5522" xyaxes="-0.4681 0.8955 0.1042 0.2736 0.873 -0.4549" childclass="main">
<inertial pos="0.874 0.5592 0.8499" mass="1.899" fullinertia="2.787 2.4 2.587 0.2941 -0.1097 -0.2062"/>
<joint name="j9" type="slide" axis="0.5877 0.3114 0.6537" range="-47.43 15.52" armature="0.8188"/>
<geom type="box" fromto="-0.7878 -0.4274 -0.7718 -0.4138 -0.7141 0.6691" size="0.06156"/>
<geom type="box" size="0.09902 0.1419 0.3185" class="main"/>
<joint name="j8" pos="-0.6189 -0.4606 -0.0767" limited="false"/>
</body>
</body>
<site name="ws" pos="1 2 3"/>
</worldbody>
<option timestep="0.03498" gravity="0.09573 3.886 3.909"><flag constraint="disable"/></option>
<actuator>
<motor joint="j1"    class="main"/>
<motor joint="j5"    class="main"/>
<motor jointinparent="j7"    />
<motor jointinparent="j8"  ctrlrange="-2 2"  class="main"/>
</actuator>
</mujoco>
