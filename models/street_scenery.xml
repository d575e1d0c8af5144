<!--
  standoff_mj street scenery, included by street.xml after scene.xml and by street_rotors.xml
  after scene_rotors.xml (so either vehicle model flies in it): a street along world +x lined
  with buildings that hide the target, an asphalt road, and three look-alike cars (same paint
  as the target) that the detector may mistake for it.
  Everything added is static or mocap, with contype=0: it never touches the flight physics;
  it occludes (mj_ray in the model detector, the picture in the rendered one).

  Street: centreline y = 0, 12 m wide asphalt from x = -200 to 1800 m. Buildings: 18 m deep,
  16 to 24 m tall, their fronts 9 m from the centreline, 40 m long with 25 m gaps (north
  side) and offset by half a period on the south side, so a camera 100 m up and 150 to 300 m
  away sees the car only over the gaps and along the street.
  Distractors (mocap, moved by standoff_mj.world.scenes): distractor0 drives the other way
  on the south lane; distractor1 is parked on a side street, distractor2 drives on a
  parallel road 120 m north.
-->
<mujoco model="standoff_street_scenery">

  <asset>
    <texture name="asphalt" type="2d" builtin="flat" rgb1="0.30 0.30 0.31" rgb2="0.26 0.26 0.27"
             mark="random" markrgb="0.4 0.4 0.4" random="0.05" width="64" height="64"/>
    <material name="asphalt" texture="asphalt" texrepeat="200 2" rgba="1 1 1 1"/>
    <material name="concrete" rgba="0.72 0.70 0.66 1"/>
    <material name="brick" rgba="0.55 0.42 0.36 1"/>
  </asset>

  <default>
    <default class="scenery">
      <geom contype="0" conaffinity="0" group="0"/>
      <default class="building">
        <geom type="box" material="concrete"/>
      </default>
    </default>
  </default>

  <worldbody>
    <geom name="road" class="scenery" type="box" pos="800 0 0.01" size="1000 6 0.01" material="asphalt"/>
    <geom name="road_north" class="scenery" type="box" pos="800 120 0.01" size="1000 5 0.01" material="asphalt"/>
    <!-- North side: 40 m blocks from x = 0, every 65 m. -->
    <geom name="bn00" class="building" pos="20 18 10" size="20 9 10"/>
    <geom name="bn01" class="building" pos="85 18 12" size="20 9 12" material="brick"/>
    <geom name="bn02" class="building" pos="150 18 9" size="20 9 9"/>
    <geom name="bn03" class="building" pos="215 18 11" size="20 9 11" material="brick"/>
    <geom name="bn04" class="building" pos="280 18 10" size="20 9 10"/>
    <geom name="bn05" class="building" pos="345 18 12" size="20 9 12" material="brick"/>
    <geom name="bn06" class="building" pos="410 18 8" size="20 9 8"/>
    <geom name="bn07" class="building" pos="475 18 11" size="20 9 11" material="brick"/>
    <geom name="bn08" class="building" pos="540 18 10" size="20 9 10"/>
    <geom name="bn09" class="building" pos="605 18 12" size="20 9 12" material="brick"/>
    <geom name="bn10" class="building" pos="670 18 9" size="20 9 9"/>
    <geom name="bn11" class="building" pos="735 18 11" size="20 9 11" material="brick"/>
    <!-- South side, offset by half a period. -->
    <geom name="bs00" class="building" pos="52 -18 11" size="20 9 11" material="brick"/>
    <geom name="bs01" class="building" pos="117 -18 9" size="20 9 9"/>
    <geom name="bs02" class="building" pos="182 -18 12" size="20 9 12" material="brick"/>
    <geom name="bs03" class="building" pos="247 -18 10" size="20 9 10"/>
    <geom name="bs04" class="building" pos="312 -18 11" size="20 9 11" material="brick"/>
    <geom name="bs05" class="building" pos="377 -18 8" size="20 9 8"/>
    <geom name="bs06" class="building" pos="442 -18 12" size="20 9 12" material="brick"/>
    <geom name="bs07" class="building" pos="507 -18 10" size="20 9 10"/>
    <geom name="bs08" class="building" pos="572 -18 11" size="20 9 11" material="brick"/>
    <geom name="bs09" class="building" pos="637 -18 9" size="20 9 9"/>
    <geom name="bs10" class="building" pos="702 -18 12" size="20 9 12" material="brick"/>
    <geom name="bs11" class="building" pos="767 -18 10" size="20 9 10"/>
    <!-- A carport over the street at x = 300-330 m: a roof on four posts and a back wall on
         the north side, which faces the gap between bn04 and bn05 (lost-and-found). -->
    <geom name="carport_roof" class="building" pos="315 0 6" size="15 8 0.4" material="brick"/>
    <geom name="carport_post0" class="building" pos="301 7.5 3" size="0.3 0.3 3"/>
    <geom name="carport_post1" class="building" pos="329 7.5 3" size="0.3 0.3 3"/>
    <geom name="carport_post2" class="building" pos="301 -7.5 3" size="0.3 0.3 3"/>
    <geom name="carport_post3" class="building" pos="329 -7.5 3" size="0.3 0.3 3"/>
    <geom name="carport_wall" class="building" pos="315 8.3 3" size="15 0.3 3" material="brick"/>

    <!-- Look-alike cars: the target's paint and shape. -->
    <body name="distractor0" mocap="true" pos="900 -3 0">
      <geom class="scenery" type="box" pos="0 0 0.55" size="2.1 0.9 0.35" material="car_paint"/>
      <geom class="scenery" type="box" pos="-0.3 0 1.15" size="1.1 0.8 0.3" material="car_glass"/>
    </body>
    <body name="distractor1" mocap="true" pos="360 40 0" quat="0.7071 0 0 0.7071">
      <geom class="scenery" type="box" pos="0 0 0.55" size="2.1 0.9 0.35" material="car_paint"/>
      <geom class="scenery" type="box" pos="-0.3 0 1.15" size="1.1 0.8 0.3" material="car_glass"/>
    </body>
    <body name="distractor2" mocap="true" pos="0 120 0">
      <geom class="scenery" type="box" pos="0 0 0.55" size="2.1 0.9 0.35" material="car_paint"/>
      <geom class="scenery" type="box" pos="-0.3 0 1.15" size="1.1 0.8 0.3" material="car_glass"/>
    </body>
  </worldbody>
</mujoco>
