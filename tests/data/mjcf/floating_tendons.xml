<mujoco model="floating_tendons">
  <!-- dircol's own test model (issue 15): a free-floating base with a ball-jointed arm and a
       hinge chain, coupled by fixed tendons with springs (one with a dead band), dampers and
       armature; tendon, position and velocity actuators. MuJoCo's numbers for it are in
       tests/data/reference/floating_tendons.json (tools/references.py). -->
  <compiler angle="radian"/>
  <option timestep="0.01" gravity="0.3 -0.2 -9.81"/>
  <default>
    <joint damping="0.05" armature="0.01"/>
    <geom density="700"/>
    <tendon damping="0.2"/>
  </default>
  <worldbody>
    <body name="base" pos="0.1 -0.2 1.0" quat="0.9 0.1 -0.3 0.2">
      <freejoint name="root"/>
      <geom type="box" size="0.2 0.1 0.05"/>
      <site name="base_tip" pos="0.2 0.1 0.05"/>
      <body name="upper" pos="0.2 0 0" euler="0.3 0.2 -0.1">
        <joint name="shoulder" type="ball" pos="-0.02 0 0" damping="0.1"/>
        <geom type="capsule" fromto="0 0 0 0.3 0.05 0" size="0.04"/>
        <body name="lower" pos="0.3 0.05 0">
          <joint name="elbow" axis="0 1 0.2" ref="0.3" stiffness="2" springref="0.5"/>
          <geom type="capsule" fromto="0 0 0 0 0 -0.25" size="0.03"/>
          <site name="hand" pos="0 0.02 -0.25"/>
        </body>
      </body>
      <body name="tail" pos="-0.2 0 0">
        <joint name="tail1" axis="0 0 1"/>
        <geom type="capsule" fromto="0 0 0 -0.2 0 0" size="0.03"/>
        <body name="tail2" pos="-0.2 0 0">
          <joint name="tail2" type="slide" axis="1 0 0.1"/>
          <joint name="tail3" axis="0 1 0"/>
          <geom type="sphere" size="0.05" pos="-0.05 0 0"/>
          <site name="tail_tip" pos="-0.1 0 0.01"/>
        </body>
      </body>
    </body>
  </worldbody>
  <tendon>
    <fixed name="coupling" stiffness="3" springlength="-0.2 0.1" armature="0.02">
      <joint joint="tail1" coef="1"/>
      <joint joint="tail3" coef="-0.5"/>
    </fixed>
    <fixed name="spring" stiffness="5" springlength="0.05">
      <joint joint="elbow" coef="0.7"/>
      <joint joint="tail2" coef="2"/>
    </fixed>
    <fixed name="at_rest" stiffness="1" damping="0.5">
      <joint joint="tail1" coef="0.3"/>
      <joint joint="elbow" coef="0.4"/>
    </fixed>
  </tendon>
  <actuator>
    <motor name="pull" tendon="coupling" gear="2" ctrlrange="-1 1"/>
    <position name="servo" joint="elbow" kp="20" kv="2"/>
    <velocity name="drive" joint="tail2" kv="3" gear="1.5"/>
    <general name="filtered" tendon="spring" gainprm="4" dyntype="filter" dynprm="0.1"/>
  </actuator>
</mujoco>
