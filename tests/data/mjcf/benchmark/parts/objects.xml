<mujoco>
  <!-- twenty objects on the bottom board (top face z = 0.45), four rows from the open
       front (x = 0.35) to the back (x = 0.75); the goal stands at the back -->

  <!-- front row -->
  <body name="can_1" pos="0.42 -0.30 0.51"><freejoint/><geom class="can"/></body>
  <!-- touching can_1, 0.5 mm into it, as resting objects do -->
  <body name="can_2" pos="0.42 -0.2405 0.51"><freejoint/><geom class="can"/></body>
  <!-- dropped from 2 mm above the board -->
  <body name="crate_1" pos="0.42 -0.12 0.502" euler="0 0 30" childclass="crate">
    <freejoint/><geom/>
  </body>
  <body name="box_wide" pos="0.42 0.03 0.495" axisangle="0 0 1 -45">
    <freejoint/><geom class="object" type="box" size="0.04 0.025 0.045" mass="0.3"/>
  </body>
  <body name="crate_2" pos="0.42 0.17 0.5" quat="0.9659258 0 0 0.2588190" childclass="crate">
    <freejoint/>
    <geom/>
    <geom class="visual" type="box" pos="0 0 0.045" size="0.031 0.041 0.006" rgba="1 0.85 0.1 1"/>
  </body>
  <body name="can_3" pos="0.42 0.30 0.51"><freejoint/><geom class="can"/></body>

  <!-- second row -->
  <!-- a crate lying on its side: turned 90 degrees about x, it stands on a 6 x 10 cm face -->
  <body name="crate_3" pos="0.52 -0.30 0.49" euler="90 0 0" childclass="crate">
    <freejoint/><geom/>
  </body>
  <!-- crate_4 and crate_5 stand face to face, touching -->
  <body name="crate_4" pos="0.52 -0.17 0.5" childclass="crate"><freejoint/><geom/></body>
  <body name="crate_5" pos="0.52 -0.09 0.5" childclass="crate"><freejoint/><geom/></body>
  <body name="can_4" pos="0.52 0.05 0.51">
    <freejoint/><geom class="can" material="" rgba="0.9 0.2 0.2 1"/>
  </body>
  <body name="tall_can" pos="0.52 0.17 0.54"><freejoint/><geom class="can" size="0.035 0.09"/></body>
  <body name="crate_6" pos="0.52 0.31 0.5" euler="0 0 200" childclass="crate">
    <freejoint/><geom/>
  </body>

  <!-- third row -->
  <body name="can_5" pos="0.62 -0.30 0.51"><freejoint/><geom class="can"/></body>
  <body name="box_flat" pos="0.62 -0.15 0.47">
    <freejoint/><geom class="object" type="box" size="0.045 0.045 0.02" density="1200"/>
  </body>
  <frame pos="0.62 0 0.45" euler="0 0 90">
    <body name="can_6" pos="0 0 0.06"><freejoint/><geom class="can"/></body>
    <body name="crate_7" pos="0.15 0 0.05" euler="0 0 15" childclass="crate">
      <freejoint/><geom/>
    </body>
  </frame>
  <!-- a can whose mass sits low: its inertia is not a uniform solid's -->
  <body name="can_7" pos="0.62 0.30 0.51">
    <freejoint/>
    <inertial pos="0 0 -0.02" mass="0.5" diaginertia="0.001 0.001 0.0005"/>
    <geom class="can"/>
  </body>

  <!-- back row: the goal between two crates -->
  <body name="goal" pos="0.70 0 0.51">
    <freejoint/><geom class="can" material="" rgba="0.1 0.75 0.2 1"/>
  </body>
  <body name="crate_8" pos="0.70 -0.22 0.5" childclass="crate"><freejoint/><geom/></body>
  <body name="crate_9" pos="0.70 0.24 0.5" childclass="crate"><freejoint/><geom/></body>
</mujoco>
