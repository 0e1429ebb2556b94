<mujoco>
  <!-- a bookshelf on the floor, open towards the arm (-x): its bottom board's top is at
       z = 0.45; panels run from the floor to the top board -->
  <body name="shelf" pos="0.55 0 0" childclass="shelf">
    <geom name="bottom_board" pos="0 0 0.43" size="0.2 0.4 0.02"/>
    <geom name="middle_board" pos="0 0 0.73" size="0.2 0.4 0.01"/>
    <geom name="top_board" pos="0 0 0.91" size="0.2 0.43 0.01"/>
    <geom name="side_left" pos="0 0.415 0.45" size="0.2 0.015 0.45"/>
    <geom name="side_right" pos="0 -0.415 0.45" size="0.2 0.015 0.45"/>
    <geom name="back_panel" pos="0.21 0 0.45" size="0.01 0.43 0.45"/>
    <geom name="label" class="visual" type="box" pos="-0.2 0 0.44" size="0.001 0.05 0.01"
          rgba="1 1 1 1"/>
  </body>
</mujoco>
