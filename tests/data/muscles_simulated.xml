<mujoco model="muscles_simulated">
  <!-- tests/data/muscles.xml without any length range (written for dircol): MuJoCo finds them
       by simulating the arm pushed both ways, dircol takes the transmissions' limits. -->
  <compiler angle="radian"/>
  <option timestep="0.005"/>
  <default>
    <joint damping="0.1"/>
    <muscle ctrlrange="0 1"/>
  </default>
  <worldbody>
    <body name="upper" pos="0 0 1">
      <joint name="shoulder" type="hinge" axis="0 1 0" range="-1.5 2.0"/>
      <geom type="capsule" fromto="0 0 0 0.3 0 0" size="0.04" mass="1.8"/>
      <body name="fore" pos="0.3 0 0">
        <joint name="elbow" type="hinge" axis="0 1 0" range="0 2.4" armature="0.01"/>
        <geom type="capsule" fromto="0 0 0 0.28 0 0" size="0.03" mass="1.2"/>
        <site name="hand" pos="0.28 0 0"/>
      </body>
    </body>
  </worldbody>
  <tendon>
    <fixed name="biarticular_flexor" limited="true" range="-0.9 1.4">
      <joint joint="shoulder" coef="0.03"/>
      <joint joint="elbow" coef="0.025"/>
    </fixed>
    <fixed name="biarticular_extensor">
      <joint joint="shoulder" coef="-0.03"/>
      <joint joint="elbow" coef="-0.02"/>
    </fixed>
  </tendon>
  <actuator>
    <muscle name="deltoid" joint="shoulder" gear="0.04"/>
    <muscle name="biceps" joint="elbow" gear="0.035" force="300" range="0.6 1.2" lmin="0.4"
            lmax="1.7"/>
    <muscle name="triceps" joint="elbow" gear="-0.03" scale="500" vmax="2" fpmax="1.5"
            fvmax="1.4" timeconst="0.02 0.06" tausmooth="0.1"/>
    <muscle name="flexor2" tendon="biarticular_flexor" gear="1.5" force="250"/>
    <muscle name="extensor2" tendon="biarticular_extensor" force="200"/>
    <general name="general_muscle" joint="shoulder" gear="-0.045" dyntype="muscle"
             gaintype="muscle" biastype="muscle" dynprm="0.015 0.05 0"
             gainprm="0.7 1.1 180 200 0.45 1.65 1.4 1.2 1.3"
             biasprm="0.7 1.1 180 200 0.45 1.65 1.4 1.2 1.3"/>
    <general name="stateless_muscle" joint="elbow" gear="0.02" dyntype="none" gaintype="muscle"
             biastype="muscle" gainprm="0.75 1.05 -1 300 0.5 1.6 1.5 1.3 1.2"
             biasprm="0.75 1.05 -1 300 0.5 1.6 1.5 1.3 1.2" forcerange="-120 0"
            />
  </actuator>
</mujoco>
