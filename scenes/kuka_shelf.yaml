# panda_shelf with the KUKA LBR iiwa of pybullet_data/kuka_iiwa/model.urdf instead of the
# Panda: the same shelf (back and side walls), the same eight movable boxes and cylinders,
# the green target cylinder behind a box that sits on the straight line to it.
#
# The robot. The iiwa has no gripper: G is a tool point on link 7's axis 3.5 cm in front of
# the flange (ocl/robots/kuka.py says why), so a pre-grasp puts the flange just off the
# target's surface. The base stands 0.35 m in front of the shelf's front edge and 0.75 m
# below its surface (the iiwa's upper arm and forearm are 0.42 and 0.40 m: from the Panda's
# place, 0.5 m before and below the edge, the elbow would start 7° from its limit). The
# initial joints put G above the front edge 6 cm over the surface, the tool pitched 0.5 rad
# down and facing into the shelf, as panda_shelf's do (the inverse kinematics of that pose,
# in the arm's vertical plane; every joint at least 14% of its range from its limits).
#
# Timing, bounds and the planner's sampling scale are panda_shelf's (see there): N = 10
# control steps of 0.2 s, joint velocities within +-0.5 rad/s, nu = 0.1 rad/s per joint.
name: kuka_shelf
robot:
  type: kuka_iiwa
  base: [-0.35, 0.0, -0.75, 0.0]          # x, y, z (m), yaw (rad) of lbr_iiwa_link_0
  initial: [0.0, -0.4051, 0.0, -1.6152, 0.0, 0.8608, 0.0]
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
  timestep: 0.005
  dt: 0.2
  horizon: 10
planner:
  sampling_scale: 0.2
