<!-- A body swimming in a windy, viscous fluid (MuJoCo's inertia-box model): a free root, a
     hinged fin and a slide, to check dircol's fluid forces against MuJoCo. Written for dircol. -->
<mujoco model="fluid">
  <option density="1200" viscosity="0.05" wind="0.3 -0.2 0.1" gravity="0 0 -9.81"/>
  <worldbody>
    <body name="hull" pos="0 0 0.5" quat="0.9 0.1 -0.2 0.3">
      <freejoint name="root"/>
      <geom type="box" size="0.3 0.1 0.05" mass="4"/>
      <site name="nose" pos="0.3 0 0"/>
      <body name="fin" pos="-0.3 0 0">
        <joint name="fin" axis="0 0 1" damping="0.1"/>
        <geom type="box" pos="-0.1 0 0" size="0.1 0.02 0.08" mass="0.5"/>
        <body name="tip" pos="-0.2 0 0">
          <joint name="tip" type="slide" axis="1 0.3 0"/>
          <geom type="capsule" fromto="0 0 0 -0.1 0 0.02" size="0.02" mass="0.2"/>
          <site name="tip" pos="-0.1 0 0"/>
        </body>
      </body>
    </body>
  </worldbody>
</mujoco>
