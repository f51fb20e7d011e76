<mujoco>
  <worldbody>
    <include file="parts/bad_part.xml"/>
  </worldbody>
</mujoco>
