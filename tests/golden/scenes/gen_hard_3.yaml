name: gen-hard-0003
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
  radius: 0.0259
  half_height: 0.0536
  pose: [0.3502, 0.0263, 0.0]
  mass: 0.65
  friction: 0.3
  color: [0.1, 0.75, 0.2, 1.0]
  movable: true
- name: blocker_box_1
  shape: box
  half_extents: [0.0278, 0.0303, 0.0536]
  pose: [0.2758, 0.0658, 0.2727]
  mass: 0.65
  friction: 0.3
  color: [0.25, 0.25, 0.45, 1.0]
  movable: true
- name: blocker_box_2
  shape: box
  half_extents: [0.033, 0.0339, 0.0509]
  pose: [0.1664, 0.05, -1.5661]
  mass: 0.65
  friction: 0.3
  color: [0.5, 0.5, 0.55, 1.0]
  movable: true
- name: cyl_3
  shape: cylinder
  radius: 0.0321
  half_height: 0.0605
  pose: [0.439, -0.0633, 0.0]
  mass: 0.65
  friction: 0.3
  color: [0.95, 0.55, 0.1, 1.0]
  movable: true
- name: box_4
  shape: box
  half_extents: [0.0332, 0.0386, 0.0491]
  pose: [0.3727, 0.1535, 0.4087]
  mass: 0.65
  friction: 0.3
  color: [0.3, 0.7, 0.75, 1.0]
  movable: true
- name: box_5
  shape: box
  half_extents: [0.0366, 0.0332, 0.0587]
  pose: [0.253, -0.0731, 1.0055]
  mass: 0.65
  friction: 0.3
  color: [0.2, 0.4, 0.85, 1.0]
  movable: true
- name: box_6
  shape: box
  half_extents: [0.0299, 0.037, 0.0643]
  pose: [0.4272, 0.0749, 0.6539]
  mass: 0.65
  friction: 0.3
  color: [0.8, 0.5, 0.6, 1.0]
  movable: true
- name: cyl_7
  shape: cylinder
  radius: 0.035
  half_height: 0.0555
  pose: [0.2681, 0.2193, 0.0]
  mass: 0.65
  friction: 0.3
  color: [0.9, 0.7, 0.15, 1.0]
  movable: true
- name: box_8
  shape: box
  half_extents: [0.0204, 0.0306, 0.0491]
  pose: [0.3567, -0.0613, 0.7579]
  mass: 0.65
  friction: 0.3
  color: [0.6, 0.3, 0.7, 1.0]
  movable: true
- name: cyl_9
  shape: cylinder
  radius: 0.0298
  half_height: 0.0574
  pose: [0.1949, 0.1653, 0.0]
  mass: 0.65
  friction: 0.3
  color: [0.45, 0.35, 0.25, 1.0]
  movable: true
- name: box_10
  shape: box
  half_extents: [0.0234, 0.0303, 0.0531]
  pose: [0.3227, -0.1128, 0.5195]
  mass: 0.65
  friction: 0.3
  color: [0.85, 0.35, 0.2, 1.0]
  movable: true
- name: box_11
  shape: box
  half_extents: [0.0298, 0.0315, 0.0519]
  pose: [0.4073, -0.2063, 0.2872]
  mass: 0.65
  friction: 0.3
  color: [0.25, 0.25, 0.45, 1.0]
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
