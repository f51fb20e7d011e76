<!-- A quadruped for contact-invariant optimization: a 9 kg trunk on a free joint and four
     legs of hip (abduction about x), thigh and calf (both about y), point feet as sites.
     Masses and lengths are those of a small electric quadruped (about 16 kg in all, legs of
     2 x 0.2 m, hips 0.36 m apart along the body and 0.2 m across). Written for dircol; no
     third-party content. At q = 0 the legs hang straight down; dircol's examples stand it on
     thigh 0.6 rad and knee -1.2 rad, the trunk 0.33 m above the ground. -->
<mujoco model="quadruped">
  <compiler angle="radian"/>
  <option timestep="0.02" gravity="0 0 -9.81"/>
  <worldbody>
    <body name="trunk" pos="0 0 0.33">
      <freejoint name="root"/>
      <geom name="trunk" type="box" size="0.2 0.08 0.05" mass="9"/>
      <body name="hip_fl" pos="0.18 0.07 0">
        <joint name="abduct_fl" axis="1 0 0"/>
        <geom name="hip_fl" type="sphere" size="0.04" mass="0.5"/>
        <body name="thigh_fl" pos="0 0.03 0">
          <joint name="hip_fl" axis="0 1 0"/>
          <geom name="thigh_fl" type="capsule" fromto="0 0 0 0 0 -0.2" size="0.025" mass="1"/>
          <body name="calf_fl" pos="0 0 -0.2">
            <joint name="knee_fl" axis="0 1 0"/>
            <geom name="calf_fl" type="capsule" fromto="0 0 0 0 0 -0.2" size="0.015" mass="0.2"/>
            <geom name="foot_fl" type="sphere" pos="0 0 -0.2" size="0.02" mass="0.05"/>
            <site name="foot_fl" pos="0 0 -0.2"/>
          </body>
        </body>
      </body>
      <body name="hip_fr" pos="0.18 -0.07 0">
        <joint name="abduct_fr" axis="1 0 0"/>
        <geom name="hip_fr" type="sphere" size="0.04" mass="0.5"/>
        <body name="thigh_fr" pos="0 -0.03 0">
          <joint name="hip_fr" axis="0 1 0"/>
          <geom name="thigh_fr" type="capsule" fromto="0 0 0 0 0 -0.2" size="0.025" mass="1"/>
          <body name="calf_fr" pos="0 0 -0.2">
            <joint name="knee_fr" axis="0 1 0"/>
            <geom name="calf_fr" type="capsule" fromto="0 0 0 0 0 -0.2" size="0.015" mass="0.2"/>
            <geom name="foot_fr" type="sphere" pos="0 0 -0.2" size="0.02" mass="0.05"/>
            <site name="foot_fr" pos="0 0 -0.2"/>
          </body>
        </body>
      </body>
      <body name="hip_hl" pos="-0.18 0.07 0">
        <joint name="abduct_hl" axis="1 0 0"/>
        <geom name="hip_hl" type="sphere" size="0.04" mass="0.5"/>
        <body name="thigh_hl" pos="0 0.03 0">
          <joint name="hip_hl" axis="0 1 0"/>
          <geom name="thigh_hl" type="capsule" fromto="0 0 0 0 0 -0.2" size="0.025" mass="1"/>
          <body name="calf_hl" pos="0 0 -0.2">
            <joint name="knee_hl" axis="0 1 0"/>
            <geom name="calf_hl" type="capsule" fromto="0 0 0 0 0 -0.2" size="0.015" mass="0.2"/>
            <geom name="foot_hl" type="sphere" pos="0 0 -0.2" size="0.02" mass="0.05"/>
            <site name="foot_hl" pos="0 0 -0.2"/>
          </body>
        </body>
      </body>
      <body name="hip_hr" pos="-0.18 -0.07 0">
        <joint name="abduct_hr" axis="1 0 0"/>
        <geom name="hip_hr" type="sphere" size="0.04" mass="0.5"/>
        <body name="thigh_hr" pos="0 -0.03 0">
          <joint name="hip_hr" axis="0 1 0"/>
          <geom name="thigh_hr" type="capsule" fromto="0 0 0 0 0 -0.2" size="0.025" mass="1"/>
          <body name="calf_hr" pos="0 0 -0.2">
            <joint name="knee_hr" axis="0 1 0"/>
            <geom name="calf_hr" type="capsule" fromto="0 0 0 0 0 -0.2" size="0.015" mass="0.2"/>
            <geom name="foot_hr" type="sphere" pos="0 0 -0.2" size="0.02" mass="0.05"/>
            <site name="foot_hr" pos="0 0 -0.2"/>
          </body>
        </body>
      </body>
    </body>
  </worldbody>
  <actuator>
    <motor name="abduct_fl" joint="abduct_fl"/>
    <motor name="hip_fl" joint="hip_fl"/>
    <motor name="knee_fl" joint="knee_fl"/>
    <motor name="abduct_fr" joint="abduct_fr"/>
    <motor name="hip_fr" joint="hip_fr"/>
    <motor name="knee_fr" joint="knee_fr"/>
    <motor name="abduct_hl" joint="abduct_hl"/>
    <motor name="hip_hl" joint="hip_hl"/>
    <motor name="knee_hl" joint="knee_hl"/>
    <motor name="abduct_hr" joint="abduct_hr"/>
    <motor name="hip_hr" joint="hip_hr"/>
    <motor name="knee_hr" joint="knee_hr"/>
  </actuator>
</mujoco>
