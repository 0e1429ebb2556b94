# The default push scene: the planar gripper must push a green box into the goal region (the
# green disc, 4.5 cm in radius) at the back left of the shelf, past a cylinder standing on
# the straight path from the box to the region and among other boxes and cylinders.
#
# Timing: N = 8 control steps of dt = 0.2 s (1.6 s of motion): the gripper first goes round
# behind the box (about 0.25 m), then pushes it 0.2 m, at the 0.5 m/s bound with some slack.
name: push_default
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
  - {name: box, shape: box, half_extents: [0.025, 0.025, 0.05], pose: [0.18, -0.02, 0.0],
     mass: 0.65, friction: 0.3, color: [0.1, 0.75, 0.2, 1.0]}
  - {name: cyl_path, shape: cylinder, radius: 0.03, half_height: 0.06, pose: [0.27, 0.09, 0.0],
     mass: 0.65, friction: 0.3, color: [0.2, 0.4, 0.85, 1.0]}
  - {name: box_right, shape: box, half_extents: [0.035, 0.025, 0.06], pose: [0.26, -0.17, 0.3],
     mass: 0.65, friction: 0.3, color: [0.9, 0.7, 0.15, 1.0]}
  - {name: cyl_back, shape: cylinder, radius: 0.03, half_height: 0.055, pose: [0.43, 0.02, 0.0],
     mass: 0.65, friction: 0.3, color: [0.6, 0.3, 0.7, 1.0]}
  - {name: box_left, shape: box, half_extents: [0.03, 0.03, 0.05], pose: [0.2, 0.29, 0.5],
     mass: 0.65, friction: 0.3, color: [0.5, 0.5, 0.55, 1.0]}
  - {name: cyl_front_right, shape: cylinder, radius: 0.03, half_height: 0.06, pose: [0.1, -0.26, 0.0],
     mass: 0.65, friction: 0.3, color: [0.3, 0.7, 0.75, 1.0]}
uncertainty:
  pose: {position: 0.01, yaw: 0.1}   # observed poses are off by up to 1 cm and 0.1 rad
  mass: [0.5, 0.8]                   # Table I
  friction: [0.2, 0.4]               # Table I
  size_scale: [0.95, 1.05]           # +-5 %
task:
  type: push
  object: box
  region: {center: [0.36, 0.2], radius: 0.045}
  timestep: 0.005
  dt: 0.2
  horizon: 8
