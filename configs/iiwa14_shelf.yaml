# A shelf in front of the KUKA iiwa 14 (beyond the paper; docs/spatial.md): two boards (z = 0.30 m
# and 0.70 m), a back wall and two side walls (boxes, 3 cm thick), and a ball (r = 7 cm) on the
# lower board. The flange reaches between the boards to (0.80, -0.05, 0.52) m with its z axis
# pointing into the shelf (+x: rpy (0, π/2, 0)). Links are capsules of radius 6 cm around the
# segments between the joints. Pose task coordinates (l = 6, configs/arms/iiwa14_pose.yaml).
#
# Fig. 10 in 3-D: the elbow (joint 4) and the wrist centre (joint 6) are virtual end-points that step
# away from the obstacles they sense (position only: orientation weight 0); the flange composes its
# pose goal with the repulsion (potential-field with an orientation). The run reaches the pose with
# every link clear of the shelf, along the whole path (the clearance between recorded steps is
# certified, vanet.planning.field.chord_clearance). Without the obstacle terms
# (--set generation.field.gain=0) the wrist clips the upper board's front edge on the way.
name: iiwa14_shelf
arm: arms/iiwa14_pose.yaml
points: [{joint: 4}, {joint: 6}, end-effector]
theta0: [0.0, 0.3, 0.0, -1.5, 0.0, 0.8, 0.0]
generation:
  network: exact
  obstacles:
    - {type: box3d, center: [0.8, 0.0, 0.30], half_extents: [0.2, 0.4, 0.015]}
    - {type: box3d, center: [0.8, 0.0, 0.70], half_extents: [0.2, 0.4, 0.015]}
    - {type: box3d, center: [1.0, 0.0, 0.50], half_extents: [0.015, 0.4, 0.215]}
    - {type: box3d, center: [0.8, 0.4, 0.50], half_extents: [0.2, 0.015, 0.215]}
    - {type: box3d, center: [0.8, -0.4, 0.50], half_extents: [0.2, 0.015, 0.215]}
    - {type: sphere, center: [0.85, 0.2, 0.385], radius: 0.07}
  link_radius: 0.06
  field: {influence: 0.15, gain: 3.0, step: 0.05}
  planners:
    - {kind: potential-field, weight: [1.0, 0.0]}   # the elbow, away from the shelf
    - {kind: potential-field, weight: [1.0, 0.0]}   # the wrist centre
    - kind: potential-field                          # the flange: pose goal + repulsion
      goal: [0.80, -0.05, 0.52]
      orientation: {rpy: [0.0, pi/2, 0.0]}
      weight: [1.0, 0.1]
      schedule: inverse-distance
  solver: {lambda0: 100.0, tol: 1.0e-3}
