<!--
  standoff_mj street scene with the rotor-speed vehicle (scene_rotors.xml: quadrotor_rotors.xml,
  ground, sky, the target) plus the street, its buildings and look-alike cars
  (street_scenery.xml).
-->
<mujoco model="standoff_street_rotors">
  <include file="scene_rotors.xml"/>
  <include file="street_scenery.xml"/>
</mujoco>
