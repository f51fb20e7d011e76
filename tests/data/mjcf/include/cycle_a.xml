<mujoco>
  <include file="cycle_b.xml"/>
</mujoco>
