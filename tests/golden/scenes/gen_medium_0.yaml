name: gen-medium-0000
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
  radius: 0.0314
  half_height: 0.054
  pose: [0.2551, -0.1547, 0.0]
  mass: 0.65
  friction: 0.3
  color: [0.1, 0.75, 0.2, 1.0]
  movable: true
- name: blocker_box_1
  shape: box
  half_extents: [0.0346, 0.0235, 0.0623]
  pose: [0.1237, -0.0697, 0.1303]
  mass: 0.65
  friction: 0.3
  color: [0.9, 0.7, 0.15, 1.0]
  movable: true
- name: box_2
  shape: box
  half_extents: [0.0225, 0.0334, 0.0579]
  pose: [0.3428, 0.1204, 0.3625]
  mass: 0.65
  friction: 0.3
  color: [0.25, 0.25, 0.45, 1.0]
  movable: true
- name: cyl_3
  shape: cylinder
  radius: 0.0308
  half_height: 0.0477
  pose: [0.2429, 0.3116, 0.0]
  mass: 0.65
  friction: 0.3
  color: [0.6, 0.3, 0.7, 1.0]
  movable: true
- name: cyl_4
  shape: cylinder
  radius: 0.0304
  half_height: 0.0564
  pose: [0.1136, 0.0985, 0.0]
  mass: 0.65
  friction: 0.3
  color: [0.8, 0.5, 0.6, 1.0]
  movable: true
- name: box_5
  shape: box
  half_extents: [0.0367, 0.0357, 0.0498]
  pose: [0.2248, -0.2452, 1.1828]
  mass: 0.65
  friction: 0.3
  color: [0.85, 0.35, 0.2, 1.0]
  movable: true
- name: box_6
  shape: box
  half_extents: [0.0316, 0.026, 0.0584]
  pose: [0.2499, -0.0598, -0.944]
  mass: 0.65
  friction: 0.3
  color: [0.5, 0.5, 0.55, 1.0]
  movable: true
- name: cyl_7
  shape: cylinder
  radius: 0.0399
  half_height: 0.064
  pose: [0.3789, -0.0021, 0.0]
  mass: 0.65
  friction: 0.3
  color: [0.45, 0.35, 0.25, 1.0]
  movable: true
- name: cyl_8
  shape: cylinder
  radius: 0.0368
  half_height: 0.0533
  pose: [0.3556, 0.3456, 0.0]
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
