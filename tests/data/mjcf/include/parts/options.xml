<mujoco>
  <option timestep="0.005"/>
  <default>
    <joint damping="0.5"/>
  </default>
</mujoco>
