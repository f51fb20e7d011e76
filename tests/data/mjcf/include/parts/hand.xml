<mujoco>
  <site name="hand" pos="0 0 -0.3"/>
</mujoco>
