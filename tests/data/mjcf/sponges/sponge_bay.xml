<!-- A small test world, written for OCL's tests, in the style of published dense shelf
     worlds whose soft sponges are approximated by rigid boxes: a three-wall bay standing on
     the floor plane, light cans at low friction, a goal can, and three sponge stand-ins.
     The stand-ins do what such worlds do: sponge_a overlaps can_1 by 4 mm, sponge_c
     overlaps sponge_b by 8 mm and sits 7 mm into the floor. `ocl scene import-mjcf` refuses
     it as it is and imports it once MuJoCo has settled it (the settle option). -->
<mujoco model="sponge_bay">
  <option timestep="0.002"/>
  <default>
    <default class="can">
      <geom type="cylinder" size="0.03 0.05" mass="0.01" friction="0.1 0.005 0.0001"
            rgba="0.8 0.8 0.85 1"/>
    </default>
    <default class="sponge">
      <geom type="box" size="0.04 0.055 0.055" mass="0.02" friction="0.8 0.005 0.0001"
            rgba="0.95 0.85 0.2 1"/>
    </default>
    <default class="wall">
      <geom type="box" rgba="0.55 0.4 0.3 1"/>
    </default>
  </default>
  <worldbody>
    <light pos="0 0 2" dir="0 0 -1"/>
    <geom name="floor" type="plane" size="0 0 0.05" rgba="0.3 0.3 0.3 1"/>
    <geom name="back_wall" class="wall" pos="0.31 0 0.075" size="0.01 0.42 0.075"/>
    <geom name="left_wall" class="wall" pos="0.15 0.41 0.075" size="0.15 0.01 0.075"/>
    <geom name="right_wall" class="wall" pos="0.15 -0.41 0.075" size="0.15 0.01 0.075"/>
    <body name="goal" pos="0.22 0 0.05"><freejoint/>
      <geom class="can" rgba="0.1 0.75 0.2 1"/></body>
    <body name="can_1" pos="0.12 0.12 0.05"><freejoint/><geom class="can"/></body>
    <body name="can_2" pos="0.12 -0.12 0.05"><freejoint/><geom class="can"/></body>
    <body name="can_3" pos="0.22 -0.2 0.05"><freejoint/><geom class="can"/></body>
    <body name="sponge_a" pos="0.12 0.039 0.055"><freejoint/><geom class="sponge"/></body>
    <body name="sponge_b" pos="0.24 0.2 0.055"><freejoint/><geom class="sponge"/></body>
    <body name="sponge_c" pos="0.24 0.302 0.048"><freejoint/><geom class="sponge"/></body>
  </worldbody>
</mujoco>
