# The default OCL scene, modelled on the paper's shelf (Agboh & Dogar, Sec. VII):
# a shelf with back and side walls, the planar gripper in front of it, eight movable
# boxes and cylinders, and a green target cylinder behind a box that overlaps the straight
# line to it, so that a straight reach along +x is blocked and the gripper must push its way
# in (the box is off-centre, so a push can move it aside).
#
# Timing: the paper's N = 5 control steps of dt = 0.2 s (one second of motion). The gripper
# starts with its finger tips just inside the shelf's front edge and G 0.38 m from the
# target, which the 0.5 m/s bound covers in 0.75 s: a reach within the horizon is possible,
# with a little slack for pushing the blocking box aside.
name: default
robot:
  type: planar_gripper
  initial: [-0.06, 0.0, 0.0]
  velocity_bounds:
    lower: [-0.5, -0.5, -3.141592653589793]
    upper: [0.5, 0.5, 3.141592653589793]
static:
  shelf: {x_min: 0.0, depth: 0.5, y_center: 0.0, width: 0.8, surface_z: 0.0,
          thickness: 0.02, wall_height: 0.15, wall_thickness: 0.02,
          walls: [back, left, right]}
objects:
  - {name: target, shape: cylinder, radius: 0.03, half_height: 0.06, pose: [0.38, 0.0, 0.0],
     mass: 0.65, friction: 0.3, color: [0.1, 0.75, 0.2, 1.0]}
  - {name: box_front, shape: box, half_extents: [0.03, 0.035, 0.06], pose: [0.22, -0.05, 0.0],
     mass: 0.65, friction: 0.3, color: [0.85, 0.35, 0.2, 1.0]}
  - {name: cyl_left, shape: cylinder, radius: 0.035, half_height: 0.06, pose: [0.26, 0.13, 0.0],
     mass: 0.65, friction: 0.3, color: [0.2, 0.4, 0.85, 1.0]}
  - {name: box_right, shape: box, half_extents: [0.035, 0.025, 0.06], pose: [0.27, -0.12, 0.3],
     mass: 0.65, friction: 0.3, color: [0.9, 0.7, 0.15, 1.0]}
  - {name: cyl_back_left, shape: cylinder, radius: 0.03, half_height: 0.055, pose: [0.41, 0.15, 0.0],
     mass: 0.65, friction: 0.3, color: [0.6, 0.3, 0.7, 1.0]}
  - {name: box_back_right, shape: box, half_extents: [0.03, 0.03, 0.05], pose: [0.41, -0.16, 0.5],
     mass: 0.65, friction: 0.3, color: [0.5, 0.5, 0.55, 1.0]}
  - {name: cyl_front_left, shape: cylinder, radius: 0.03, half_height: 0.06, pose: [0.12, 0.24, 0.0],
     mass: 0.65, friction: 0.3, color: [0.3, 0.7, 0.75, 1.0]}
  - {name: box_front_right, shape: box, half_extents: [0.03, 0.04, 0.055], pose: [0.12, -0.25, -0.2],
     mass: 0.65, friction: 0.3, color: [0.8, 0.5, 0.6, 1.0]}
  - {name: cyl_far_left, shape: cylinder, radius: 0.03, half_height: 0.06, pose: [0.43, 0.31, 0.0],
     mass: 0.65, friction: 0.3, color: [0.45, 0.35, 0.25, 1.0]}
target: target
uncertainty:
  pose: {position: 0.01, yaw: 0.1}   # observed poses are off by up to 1 cm and 0.1 rad
  mass: [0.5, 0.8]                   # Table I
  friction: [0.2, 0.4]               # Table I
  size_scale: [0.95, 1.05]           # Table I gives no size range; +-5 %
task:
  timestep: 0.005   # 0.005 s gives the same divergence ratios as 0.002 s, 2.5x cheaper
  dt: 0.2           # Table I
  horizon: 5        # Table I
