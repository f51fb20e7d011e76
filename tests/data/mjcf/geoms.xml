<mujoco model="geoms">
  <!-- One moving body per geom case; every body's inertia comes from its geoms (no <inertial>)
       unless it says otherwise. Angles in degrees (MuJoCo's default). Checked by tests/mjcf.rs
       against closed forms derived there. -->
  <worldbody>
    <!-- World geoms carry no mass. -->
    <geom name="floor" type="plane" size="5 5 0.1"/>
    <geom type="box" size="1 1 1" mass="1000"/>

    <!-- Capsule by size, offset: radius 0.1, half-length 0.3, density 800. -->
    <body name="capsule_size" pos="0 0 1">
      <joint axis="0 1 0"/>
      <geom type="capsule" size="0.1 0.3" pos="0.1 0.2 0.3" density="800"/>
    </body>

    <!-- Capsule by fromto: radius 0.05, segment (0.1 0 0) to (0.4 0.4 0), length 0.5. -->
    <body name="capsule_fromto">
      <joint axis="0 1 0"/>
      <geom type="capsule" fromto="0.1 0 0  0.4 0.4 0" size="0.05"/>
    </body>

    <!-- Box rotated 30 degrees about z, explicit mass. -->
    <body name="box_euler">
      <joint type="slide"/>
      <geom type="box" size="0.1 0.2 0.3" euler="0 0 30" mass="3"/>
    </body>

    <!-- Box by fromto: the cross-section is size[0] by size[0], half the length in size[2]. -->
    <body name="box_fromto">
      <joint/>
      <geom type="box" fromto="0 0 -0.5  0 0 0.5" size="0.1" mass="2"/>
    </body>

    <!-- Cylinder: radius 0.15, half-length 0.4, density 2000. -->
    <body name="cylinder">
      <joint/>
      <geom type="cylinder" size="0.15 0.4" density="2000"/>
    </body>

    <!-- Sphere (the default type) with an explicit mass, which overrides density. -->
    <body name="sphere_mass">
      <joint/>
      <geom size="0.2" mass="2.5" density="123"/>
    </body>

    <!-- Ellipsoid, default density 1000. -->
    <body name="ellipsoid">
      <joint/>
      <geom type="ellipsoid" size="0.1 0.2 0.3"/>
    </body>

    <!-- Two geoms: summed by the parallel-axis theorem about their common centre of mass. -->
    <body name="two_geoms">
      <joint/>
      <geom type="sphere" size="0.1" pos="0.3 0 0" mass="2"/>
      <geom type="box" size="0.1 0.1 0.2" pos="-0.2 0.1 0" mass="1" euler="90 0 0"/>
    </body>

    <!-- Geoms outside inertiagrouprange (0 to 5) give no inertia: only the first counts. -->
    <body name="group_filter">
      <joint/>
      <geom size="0.1" mass="1"/>
      <geom size="0.5" mass="100" group="6"/>
    </body>

    <!-- An <inertial> wins over geoms (inertiafromgeom="auto"), even a mesh geom's. -->
    <body name="with_inertial">
      <joint/>
      <geom type="box" size="1 1 1"/>
      <geom type="mesh" mesh="not_loaded"/>
      <inertial pos="0 0 0.1" mass="4" diaginertia="0.1 0.2 0.25"/>
    </body>

    <!-- A moving body without mass of its own is fine when a body welded to it has mass,
         here a grandchild through a massless child without joints (MuJoCo 4). -->
    <body name="carrier">
      <joint/>
      <body name="bracket">
        <body name="payload">
          <geom size="0.1"/>
        </body>
      </body>
    </body>

    <!-- A static body (no joint anywhere up the tree) may hold a plane. -->
    <body name="static" pos="1 0 0">
      <geom type="plane" size="1 1 0.1"/>
      <site name="static_site"/>
    </body>
  </worldbody>
</mujoco>
