<mujoco>
  <!-- a seven-joint arm (Panda-like proportions), written for the tests -->
  <body name="link0" pos="-0.1 0 0.3" childclass="arm">
    <geom fromto="0 0 0 0 0 0.1"/>
    <body name="link1" pos="0 0 0.333">
      <joint name="joint1" axis="0 0 1"/>
      <geom fromto="0 0 -0.15 0 0 0"/>
      <body name="link2" euler="-90 0 0">
        <joint name="joint2" axis="0 0 1" range="-100 100"/>
        <geom fromto="0 0 0 0 -0.2 0"/>
        <body name="link3" pos="0 -0.316 0" axisangle="1 0 0 90">
          <joint name="joint3" axis="0 0 1"/>
          <geom fromto="0 0 -0.1 0.08 0 0"/>
          <body name="link4" pos="0.0825 0 0" quat="0.7071068 0.7071068 0 0">
            <joint name="joint4" axis="0 0 1" range="-176 -4"/>
            <geom fromto="0 0 0 -0.08 0.2 0"/>
            <body name="link5" pos="-0.0825 0.384 0" euler="-90 0 0">
              <joint name="joint5" axis="0 0 1"/>
              <geom fromto="0 0 -0.2 0 0 0" size="0.04"/>
              <body name="link6" euler="90 0 0">
                <joint name="joint6" axis="0 0 1" range="-5 215"/>
                <geom fromto="0 0 0 0.088 0 0" size="0.04"/>
                <body name="link7" pos="0.088 0 0" euler="90 0 0">
                  <joint name="joint7" axis="0 0 1"/>
                  <geom fromto="0 0 0 0 0 0.1" size="0.035"/>
                  <body name="hand" pos="0 0 0.107" euler="0 0 -45">
                    <geom type="box" size="0.02 0.1 0.03" pos="0 0 0.03"/>
                    <body name="left_finger" pos="0 0 0.0584" childclass="finger">
                      <joint name="finger_left"/>
                      <geom pos="0 0.01 0.025"/>
                    </body>
                    <body name="right_finger" pos="0 0 0.0584" childclass="finger">
                      <joint name="finger_right" axis="0 -1 0"/>
                      <geom pos="0 -0.01 0.025"/>
                    </body>
                  </body>
                </body>
              </body>
            </body>
          </body>
        </body>
      </body>
    </body>
  </body>
</mujoco>
