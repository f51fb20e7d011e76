<mujoco>
  <body>
    <geom size="0.1"/>
    <joint dampnig="1"/>
  </body>
</mujoco>
