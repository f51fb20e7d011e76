<mujoco model="included">
  <!-- tests/mjcf.rs: includes at the top, inside a body and nested (parts/arm.xml includes
       hand.xml beside it, relative to itself). -->
  <include file="parts/options.xml"/>
  <worldbody>
    <body name="base">
      <joint name="slide" type="slide"/>
      <geom size="0.1"/>
      <include file="parts/arm.xml"/>
    </body>
  </worldbody>
</mujoco>
