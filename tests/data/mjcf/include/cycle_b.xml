<mujoco>

  <include file="cycle_a.xml"/>
</mujoco>
