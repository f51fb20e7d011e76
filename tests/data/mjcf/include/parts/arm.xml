<mujoco>
  <body name="arm" pos="0 0 -0.3">
    <joint name="hinge" frictionloss="0.2"/>
    <geom type="capsule" fromto="0 0 0 0 0 -0.3" size="0.05"/>
    <include file="hand.xml"/>
  </body>
</mujoco>
