<!-- A falling cat in its simplest form (Kane & Scher, 1969): two equal halves of a body joined
     at the waist, floating free without gravity, driven only at the waist (bend about y, bend
     about z, twist about x). Its total angular momentum is zero and stays zero, yet it can
     turn itself over by moving its halves. Written for dircol; no third-party content. -->
<mujoco model="cat">
  <option timestep="0.02" gravity="0 0 0"/>
  <worldbody>
    <body name="front" pos="0 0 0">
      <freejoint name="root"/>
      <geom name="front" type="capsule" fromto="-0.3 0 0 -0.02 0 0" size="0.06" mass="2"/>
      <site name="head" pos="-0.3 0 0"/>
      <body name="back" pos="0 0 0">
        <joint name="bend_y" axis="0 1 0"/>
        <joint name="bend_z" axis="0 0 1"/>
        <joint name="twist" axis="1 0 0"/>
        <geom name="back" type="capsule" fromto="0.02 0 0 0.3 0 0" size="0.06" mass="2"/>
        <site name="tail" pos="0.3 0 0"/>
      </body>
    </body>
  </worldbody>
  <actuator>
    <motor name="bend_y" joint="bend_y"/>
    <motor name="bend_z" joint="bend_z"/>
    <motor name="twist" joint="twist"/>
  </actuator>
</mujoco>
