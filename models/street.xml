<!--
  standoff_mj street scene: the default scene (scene.xml: the force-lag vehicle, ground, sky,
  the target) plus the street, its buildings and look-alike cars (street_scenery.xml).
-->
<mujoco model="standoff_street">
  <include file="scene.xml"/>
  <include file="street_scenery.xml"/>
</mujoco>
