# The paper's setup with an arm (Agboh & Dogar, Sec. VII, a UR5 reaching into a shelf):
# the Franka Panda of pybullet_data/franka_panda/panda.urdf on a fixed base in front of a
# shelf with back and side walls, eight movable boxes and cylinders, and a green target
# cylinder behind a box that sits on the straight line to it (a straight reach is blocked:
# the hand has to push its way in).
#
# Geometry. The shelf surface is at z = 0; the base stands 0.5 m in front of the shelf's
# front edge and 0.5 m below its surface (a Panda on a low pedestal reaching up and forward
# into a shelf at table height). From there the hand sweeps just above the surface: the
# pre-grasp puts G (the panda_grasptarget frame between the finger pads) on the target's
# centre, 6 cm above the surface, with the approach axis pitched 0.5 rad down so that the
# wrist rides above the hand (ocl/robots/panda.py explains why). The hand is 21 cm wide
# across its fingers' opening axis, so objects within ~13 cm of the approach line get pushed.
# The arm starts with G above the shelf's front edge at the pre-grasp height and pitch,
# facing into the shelf (finger tips 6 mm inside, as the planar gripper's default start);
# the initial joints below are the inverse kinematics of that pose (ocl.robots.ik from 150
# random seeds), the solution closest in joint space to the target's pre-grasp among those
# at least 15% of each joint's range away from its limits.
#
# Timing and bounds. N = 10 control steps of dt = 0.2 s (Table I's dt; 2 s of motion, where
# the planar gripper's default scene has N = 5): the joint-space straight line from the
# start to the pre-grasp of the target 0.28 m away moves no joint more than 0.9 rad, which
# the +-0.5 rad/s bounds cover in 1.8 s, leaving a little slack for pushing the blocking box
# aside. Why so slow: the URDF gives every link 0.1 kg m² of inertia, so the wrist joints
# (12 N m) reach at most ~15-30 rad/s²; a velocity step of 0.5 rad/s takes them 20-30 ms,
# and larger steps saturate the motors, where the two engines' drives part ways by
# millimetres (within 0.5 rad/s they track a joint-velocity sequence within a fraction of a
# millimetre of each other at G; see ocl/conformance.py). Table I's +-pi rad/s exceeds even
# the URDF's velocity limits (2.175 / 2.61 rad/s). sampling_scale 0.2 (planner section):
# nu = 0.1 rad/s per joint moves G about 2.5 cm per control step over seven joints, as the
# default scene's 0.25 x 0.5 m/s does for the planar gripper.
name: panda_shelf
robot:
  type: panda
  base: [-0.5, 0.0, -0.5, 0.0]            # x, y, z (m), yaw (rad) of panda_link0
  finger_opening: 0.076                   # gap between the finger pads (m), held open
  initial: [0.264, -0.6387, -0.2893, -2.5111, -0.5754, 2.9425, -1.9263]
  velocity_bounds:
    lower: [-0.5, -0.5, -0.5, -0.5, -0.5, -0.5, -0.5]
    upper: [0.5, 0.5, 0.5, 0.5, 0.5, 0.5, 0.5]
static:
  shelf: {x_min: 0.0, depth: 0.42, y_center: 0.0, width: 0.7, surface_z: 0.0,
          thickness: 0.02, wall_height: 0.15, wall_thickness: 0.02,
          walls: [back, left, right]}
objects:
  - {name: target, shape: cylinder, radius: 0.03, half_height: 0.06, pose: [0.28, 0.0, 0.0],
     mass: 0.65, friction: 0.3, color: [0.1, 0.75, 0.2, 1.0]}
  - {name: box_front, shape: box, half_extents: [0.03, 0.035, 0.06], pose: [0.16, 0.03, 0.0],
     mass: 0.65, friction: 0.3, color: [0.85, 0.35, 0.2, 1.0]}
  - {name: cyl_right, shape: cylinder, radius: 0.035, half_height: 0.06, pose: [0.2, -0.12, 0.0],
     mass: 0.65, friction: 0.3, color: [0.2, 0.4, 0.85, 1.0]}
  - {name: box_left, shape: box, half_extents: [0.035, 0.025, 0.06], pose: [0.24, 0.15, 0.3],
     mass: 0.65, friction: 0.3, color: [0.9, 0.7, 0.15, 1.0]}
  - {name: cyl_back_left, shape: cylinder, radius: 0.03, half_height: 0.055, pose: [0.36, 0.12, 0.0],
     mass: 0.65, friction: 0.3, color: [0.6, 0.3, 0.7, 1.0]}
  - {name: box_back_right, shape: box, half_extents: [0.03, 0.03, 0.05], pose: [0.35, -0.13, 0.5],
     mass: 0.65, friction: 0.3, color: [0.5, 0.5, 0.55, 1.0]}
  - {name: cyl_front_left, shape: cylinder, radius: 0.03, half_height: 0.06, pose: [0.08, 0.25, 0.0],
     mass: 0.65, friction: 0.3, color: [0.3, 0.7, 0.75, 1.0]}
  - {name: box_front_right, shape: box, half_extents: [0.03, 0.04, 0.055], pose: [0.08, -0.26, -0.2],
     mass: 0.65, friction: 0.3, color: [0.8, 0.5, 0.6, 1.0]}
target: target
uncertainty:
  pose: {position: 0.01, yaw: 0.1}   # observed poses are off by up to 1 cm and 0.1 rad
  mass: [0.5, 0.8]                   # Table I
  friction: [0.2, 0.4]               # Table I
  size_scale: [0.95, 1.05]           # Table I gives no size range; +-5 %
task:
  timestep: 0.005   # as the default scene; the arm's servo gains are stable at this step
  dt: 0.2           # Table I
  horizon: 10       # see "Timing and bounds" above
planner:
  sampling_scale: 0.2
