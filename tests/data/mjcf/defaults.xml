<mujoco model="defaults">
  <!-- Default classes: nesting, childclass through nested bodies, class overrides and motor
       defaults. Checked by tests/mjcf.rs. -->
  <compiler angle="radian"/>
  <default>
    <joint damping="0.1" armature="0.01"/>
    <site pos="0 0 0.5"/>
    <motor gear="2" ctrlrange="-1 1"/>
    <default class="stiff">
      <joint stiffness="5" damping="0.5"/>
      <default class="stiffer">
        <joint stiffness="50"/>
        <site pos="0 0 0.25" euler="0 0 1.5"/>
        <motor gear="7"/>
      </default>
    </default>
    <default class="slider">
      <joint type="slide" axis="2 0 0" range="-0.5 0.5"/>
      <!-- Actuator shortcuts share one default: this ctrlrange reaches motors too. -->
      <position ctrlrange="-3 3" kp="10"/>
    </default>
    <!-- The nested classes above see this too: a class's own elements are read first. -->
    <geom type="sphere" size="0.1" density="500"/>
  </default>

  <worldbody>
    <body name="a">
      <joint name="a_main"/>
      <geom/>
      <site name="a_site"/>
      <body name="b" childclass="stiff" pos="0 0 -1">
        <joint name="b_stiff"/>
        <geom size="0.2"/>
        <body name="c" pos="0 0 -1">
          <joint name="c_stiff"/>
          <joint name="c_stiffer" class="stiffer"/>
          <joint name="c_slider" class="slider"/>
          <joint name="c_own" class="stiff" stiffness="9"/>
          <geom/>
          <body name="d" childclass="stiffer" pos="0 0 -1">
            <joint name="d_joint"/>
            <geom/>
            <site name="d_site"/>
            <site name="d_main" class="main"/>
            <!-- An orientation of the element's own replaces the class's euler. -->
            <site name="d_own" quat="0 1 0 0"/>
          </body>
        </body>
      </body>
    </body>
  </worldbody>

  <actuator>
    <motor name="m_main" joint="a_main"/>
    <motor name="m_stiffer" joint="d_joint" class="stiffer"/>
    <motor name="m_own" joint="b_stiff" gear="3" ctrllimited="false"/>
    <motor name="m_slider" joint="c_slider" class="slider" gear="0.5 0 0 0 0 0"/>
  </actuator>
</mujoco>
