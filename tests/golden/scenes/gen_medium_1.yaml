name: gen-medium-0001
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
  radius: 0.0301
  half_height: 0.0643
  pose: [0.268, 0.1436, 0.0]
  mass: 0.65
  friction: 0.3
  color: [0.1, 0.75, 0.2, 1.0]
  movable: true
- name: blocker_box_1
  shape: box
  half_extents: [0.0351, 0.0308, 0.0516]
  pose: [0.1391, 0.0569, 0.9061]
  mass: 0.65
  friction: 0.3
  color: [0.2, 0.4, 0.85, 1.0]
  movable: true
- name: box_2
  shape: box
  half_extents: [0.0281, 0.0241, 0.0502]
  pose: [0.1643, 0.1562, 0.7865]
  mass: 0.65
  friction: 0.3
  color: [0.45, 0.35, 0.25, 1.0]
  movable: true
- name: cyl_3
  shape: cylinder
  radius: 0.0359
  half_height: 0.0558
  pose: [0.2482, 0.2604, 0.0]
  mass: 0.65
  friction: 0.3
  color: [0.8, 0.5, 0.6, 1.0]
  movable: true
- name: cyl_4
  shape: cylinder
  radius: 0.0388
  half_height: 0.0458
  pose: [0.2297, -0.3501, 0.0]
  mass: 0.65
  friction: 0.3
  color: [0.25, 0.25, 0.45, 1.0]
  movable: true
- name: cyl_5
  shape: cylinder
  radius: 0.0378
  half_height: 0.0569
  pose: [0.4052, 0.1518, 0.0]
  mass: 0.65
  friction: 0.3
  color: [0.9, 0.7, 0.15, 1.0]
  movable: true
- name: cyl_6
  shape: cylinder
  radius: 0.0363
  half_height: 0.048
  pose: [0.3416, 0.2297, 0.0]
  mass: 0.65
  friction: 0.3
  color: [0.6, 0.3, 0.7, 1.0]
  movable: true
- name: box_7
  shape: box
  half_extents: [0.036, 0.0238, 0.0466]
  pose: [0.4383, -0.0225, 1.116]
  mass: 0.65
  friction: 0.3
  color: [0.5, 0.5, 0.55, 1.0]
  movable: true
- name: box_8
  shape: box
  half_extents: [0.0201, 0.0329, 0.0594]
  pose: [0.2646, 0.0218, 1.0542]
  mass: 0.65
  friction: 0.3
  color: [0.3, 0.7, 0.75, 1.0]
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
