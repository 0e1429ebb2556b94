name: gen-easy-0004-k3
robot:
  type: planar_gripper
  initial: [-0.06, 0.0, 0.0]
  velocity_bounds:
    lower: [-0.5, -0.5, -3.141592653589793]
    upper: [0.5, 0.5, 3.141592653589793]
  gripper:
    palm_half_extents: [0.02, 0.07, 0.03]
    finger_length: 0.08
    finger_half_thickness: 0.008
    opening: 0.1
    mass: 1.0
    grasp_depth: 0.045
    clearance: 0.004
static:
  shelf:
    x_min: 0.0
    depth: 0.5
    y_center: 0.0
    width: 0.8
    surface_z: 0.0
    thickness: 0.02
    wall_height: 0.15
    wall_thickness: 0.02
    walls: [back, left, right]
  obstacles: []
objects:
- name: target
  shape: cylinder
  radius: 0.0344
  half_height: 0.0577
  pose: [0.372, -0.1341, 0.0]
  mass: 0.65
  friction: 0.3
  color: [0.1, 0.75, 0.2, 1.0]
  movable: true
- name: blocker_cyl_1
  shape: cylinder
  radius: 0.0385
  half_height: 0.0545
  pose: [0.2141, -0.0391, 0.0]
  mass: 0.65
  friction: 0.3
  color: [0.95, 0.55, 0.1, 1.0]
  movable: true
- name: cyl_2
  shape: cylinder
  radius: 0.0305
  half_height: 0.0644
  pose: [0.0888, 0.0871, 0.0]
  mass: 0.65
  friction: 0.3
  color: [0.85, 0.35, 0.2, 1.0]
  movable: true
- name: cyl_3
  shape: cylinder
  radius: 0.0391
  half_height: 0.0583
  pose: [0.175, -0.221, 0.0]
  mass: 0.65
  friction: 0.3
  color: [0.2, 0.4, 0.85, 1.0]
  movable: true
target: target
uncertainty:
  pose: {position: 0.01, yaw: 0.1}
  per_object: {}
  mass: [0.5, 0.8]
  friction: [0.2, 0.4]
  size_scale: [0.95, 1.05]
task: {timestep: 0.005, dt: 0.2, horizon: 5, goal_alpha: 10.0, topple_angle: 0.7853981633974483,
  drop_margin: 0.02}
planner: {}
