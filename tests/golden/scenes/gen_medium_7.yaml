name: gen-medium-0007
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
  radius: 0.0313
  half_height: 0.0635
  pose: [0.347, -0.0879, 0.0]
  mass: 0.65
  friction: 0.3
  color: [0.1, 0.75, 0.2, 1.0]
  movable: true
- name: blocker_box_1
  shape: box
  half_extents: [0.0251, 0.0289, 0.0551]
  pose: [0.2584, -0.0117, 0.1681]
  mass: 0.65
  friction: 0.3
  color: [0.6, 0.3, 0.7, 1.0]
  movable: true
- name: box_2
  shape: box
  half_extents: [0.0232, 0.0323, 0.0459]
  pose: [0.2331, 0.3337, -1.4587]
  mass: 0.65
  friction: 0.3
  color: [0.9, 0.7, 0.15, 1.0]
  movable: true
- name: cyl_3
  shape: cylinder
  radius: 0.0327
  half_height: 0.0549
  pose: [0.3089, -0.2067, 0.0]
  mass: 0.65
  friction: 0.3
  color: [0.8, 0.5, 0.6, 1.0]
  movable: true
- name: box_4
  shape: box
  half_extents: [0.0201, 0.0366, 0.0481]
  pose: [0.3199, 0.1934, -0.7301]
  mass: 0.65
  friction: 0.3
  color: [0.95, 0.55, 0.1, 1.0]
  movable: true
- name: box_5
  shape: box
  half_extents: [0.0308, 0.0302, 0.0624]
  pose: [0.1615, -0.2798, -0.4359]
  mass: 0.65
  friction: 0.3
  color: [0.2, 0.4, 0.85, 1.0]
  movable: true
- name: cyl_6
  shape: cylinder
  radius: 0.0307
  half_height: 0.0646
  pose: [0.2202, -0.2083, 0.0]
  mass: 0.65
  friction: 0.3
  color: [0.3, 0.7, 0.75, 1.0]
  movable: true
- name: box_7
  shape: box
  half_extents: [0.0219, 0.0394, 0.0493]
  pose: [0.437, 0.1298, 0.5396]
  mass: 0.65
  friction: 0.3
  color: [0.85, 0.35, 0.2, 1.0]
  movable: true
- name: box_8
  shape: box
  half_extents: [0.0369, 0.0389, 0.0631]
  pose: [0.4358, 0.0217, 0.219]
  mass: 0.65
  friction: 0.3
  color: [0.45, 0.35, 0.25, 1.0]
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
