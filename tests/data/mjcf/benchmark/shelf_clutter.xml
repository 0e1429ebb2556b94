<!-- A test world in the style of published MuJoCo shelf benchmarks (written for OCL's
     tests): a seven-joint arm on a pedestal in front of a bookshelf, twenty cylinders and
     boxes on the shelf's bottom board, some touching, and a goal object at the back.
     It uses what such worlds use: includes from a subfolder, default classes and
     childclass, degrees with euler, axis-angle and quaternion orientations, a frame,
     masses from density, materials, the robot's actuators, tendon and equality. -->
<mujoco model="shelf_clutter">
  <compiler angle="degree" autolimits="true"/>
  <option timestep="0.002" gravity="0 0 -9.81" integrator="implicitfast"/>

  <include file="parts/defaults.xml"/>

  <asset>
    <material name="oak" rgba="0.62 0.47 0.3 1"/>
    <material name="tin" rgba="0.7 0.72 0.75 1"/>
    <material name="cardboard" rgba="0.76 0.6 0.42 1"/>
  </asset>

  <worldbody>
    <light name="sun" pos="0 0 3" dir="0 0 -1"/>
    <geom name="floor" type="plane" size="0 0 0.05" rgba="0.3 0.3 0.3 1"/>
    <!-- the arm's pedestal: a static cylinder, wholly below the shelf's bottom board -->
    <geom name="pedestal" type="cylinder" pos="-0.1 0 0.15" size="0.1 0.15" rgba="0.2 0.2 0.2 1"/>
    <include file="parts/shelf.xml"/>
    <include file="parts/arm.xml"/>
    <include file="parts/objects.xml"/>
  </worldbody>

  <tendon>
    <fixed name="finger_split">
      <joint joint="finger_left" coef="0.5"/>
      <joint joint="finger_right" coef="0.5"/>
    </fixed>
  </tendon>
  <equality>
    <joint name="fingers_mirror" joint1="finger_left" joint2="finger_right"/>
  </equality>
  <actuator>
    <position name="a1" joint="joint1" kp="200"/>
    <position name="a2" joint="joint2" kp="200"/>
    <position name="a3" joint="joint3" kp="200"/>
    <position name="a4" joint="joint4" kp="200"/>
    <position name="a5" joint="joint5" kp="50"/>
    <position name="a6" joint="joint6" kp="50"/>
    <position name="a7" joint="joint7" kp="50"/>
    <position name="grip" tendon="finger_split" kp="100" ctrlrange="0 0.04"/>
  </actuator>
  <sensor>
    <framepos name="goal_pos" objtype="body" objname="goal"/>
  </sensor>
</mujoco>
