name: gen-medium-0002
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
  radius: 0.0276
  half_height: 0.0545
  pose: [0.3518, -0.1306, 0.0]
  mass: 0.65
  friction: 0.3
  color: [0.1, 0.75, 0.2, 1.0]
  movable: true
- name: blocker_box_1
  shape: box
  half_extents: [0.0287, 0.0334, 0.0535]
  pose: [0.1747, -0.0903, 0.4184]
  mass: 0.65
  friction: 0.3
  color: [0.25, 0.25, 0.45, 1.0]
  movable: true
- name: box_2
  shape: box
  half_extents: [0.0302, 0.0378, 0.0605]
  pose: [0.2355, 0.155, -0.5713]
  mass: 0.65
  friction: 0.3
  color: [0.45, 0.35, 0.25, 1.0]
  movable: true
- name: box_3
  shape: box
  half_extents: [0.0221, 0.024, 0.0627]
  pose: [0.4311, -0.0495, 0.5649]
  mass: 0.65
  friction: 0.3
  color: [0.8, 0.5, 0.6, 1.0]
  movable: true
- name: cyl_4
  shape: cylinder
  radius: 0.0342
  half_height: 0.0616
  pose: [0.2614, -0.227, 0.0]
  mass: 0.65
  friction: 0.3
  color: [0.95, 0.55, 0.1, 1.0]
  movable: true
- name: box_5
  shape: box
  half_extents: [0.0208, 0.034, 0.0541]
  pose: [0.0859, -0.255, 1.2495]
  mass: 0.65
  friction: 0.3
  color: [0.9, 0.7, 0.15, 1.0]
  movable: true
- name: cyl_6
  shape: cylinder
  radius: 0.0267
  half_height: 0.0454
  pose: [0.252, 0.3499, 0.0]
  mass: 0.65
  friction: 0.3
  color: [0.85, 0.35, 0.2, 1.0]
  movable: true
- name: cyl_7
  shape: cylinder
  radius: 0.0336
  half_height: 0.0573
  pose: [0.3445, 0.0441, 0.0]
  mass: 0.65
  friction: 0.3
  color: [0.5, 0.5, 0.55, 1.0]
  movable: true
- name: box_8
  shape: box
  half_extents: [0.0259, 0.0385, 0.0607]
  pose: [0.4142, -0.2004, -1.5305]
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
