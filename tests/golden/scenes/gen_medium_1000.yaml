name: gen-medium-1000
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
  radius: 0.0302
  half_height: 0.0591
  pose: [0.3089, -0.095, 0.0]
  mass: 0.65
  friction: 0.3
  color: [0.1, 0.75, 0.2, 1.0]
  movable: true
- name: blocker_box_1
  shape: box
  half_extents: [0.0397, 0.0334, 0.0506]
  pose: [0.1294, -0.0105, -0.9302]
  mass: 0.65
  friction: 0.3
  color: [0.3, 0.7, 0.75, 1.0]
  movable: true
- name: blocker_box_2
  shape: box
  half_extents: [0.0204, 0.0258, 0.0526]
  pose: [0.1874, -0.1048, -0.5623]
  mass: 0.65
  friction: 0.3
  color: [0.45, 0.35, 0.25, 1.0]
  movable: true
- name: box_3
  shape: box
  half_extents: [0.0211, 0.0314, 0.0638]
  pose: [0.3022, 0.1877, 0.7046]
  mass: 0.65
  friction: 0.3
  color: [0.6, 0.3, 0.7, 1.0]
  movable: true
- name: cyl_4
  shape: cylinder
  radius: 0.0384
  half_height: 0.0554
  pose: [0.2606, 0.0014, 0.0]
  mass: 0.65
  friction: 0.3
  color: [0.2, 0.4, 0.85, 1.0]
  movable: true
- name: box_5
  shape: box
  half_extents: [0.0396, 0.0279, 0.0541]
  pose: [0.2515, -0.2065, -0.7091]
  mass: 0.65
  friction: 0.3
  color: [0.5, 0.5, 0.55, 1.0]
  movable: true
- name: cyl_6
  shape: cylinder
  radius: 0.0383
  half_height: 0.0637
  pose: [0.3756, 0.0359, 0.0]
  mass: 0.65
  friction: 0.3
  color: [0.8, 0.5, 0.6, 1.0]
  movable: true
- name: cyl_7
  shape: cylinder
  radius: 0.0315
  half_height: 0.0574
  pose: [0.0661, 0.293, 0.0]
  mass: 0.65
  friction: 0.3
  color: [0.95, 0.55, 0.1, 1.0]
  movable: true
- name: cyl_8
  shape: cylinder
  radius: 0.0302
  half_height: 0.0533
  pose: [0.404, -0.1323, 0.0]
  mass: 0.65
  friction: 0.3
  color: [0.85, 0.35, 0.2, 1.0]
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
