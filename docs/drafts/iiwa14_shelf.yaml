# DRAFT for phase 2 of issue #16 — not loaded by vanet yet (it needs the pose planner, 3-D obstacles
# in the potential-field planner and link radii in the config; see docs/spatial.md, "Wiring").
#
# A shelf in front of the iiwa 14: two boards (z = 0.30 m and 0.75 m), a back wall and two side
# walls (boxes, 3 cm thick), and a ball (r = 7 cm) on the lower board. The flange reaches between
# the boards to (0.80, -0.05, 0.52) m with its z axis pointing into the shelf (+x: rpy (0, π/2, 0)).
# Links are capsules of radius 6 cm around the segments between the joints. With the end-effector
# alone (no obstacle terms) today's generator reaches the pose (55 steps, 0.002 mm, 0.03°) at a
# posture 12 cm clear of the shelf, but a link grazes the lower board's edge on the way (clearance
# -2 mm): the case for the virtual points' repulsion (Fig. 10 in 3-D). tests/test_obstacles3d.py
# reads `obstacles` and checks that a collision-free posture reaches the goal.
name: iiwa14_shelf
arm: arms/iiwa14_pose.yaml
points: [{joint: 4}, {joint: 6}, end-effector]
theta0: [0.0, 0.5, 0.0, -1.2, 0.0, 0.8, 0.0]
link_radius: 0.06
obstacles:
  - {type: box3d, center: [0.8, 0.0, 0.30], half_extents: [0.2, 0.4, 0.015]}
  - {type: box3d, center: [0.8, 0.0, 0.75], half_extents: [0.2, 0.4, 0.015]}
  - {type: box3d, center: [1.0, 0.0, 0.525], half_extents: [0.015, 0.4, 0.24]}
  - {type: box3d, center: [0.8, 0.4, 0.525], half_extents: [0.2, 0.015, 0.24]}
  - {type: box3d, center: [0.8, -0.4, 0.525], half_extents: [0.2, 0.015, 0.24]}
  - {type: sphere, center: [0.85, 0.2, 0.385], radius: 0.07}
generation:
  network: exact
  field: {influence: 0.15, gain: 3.0, step: 0.05}
  planners:
    - {kind: potential-field, weight: [1.0, 1.0, 1.0, 0.0, 0.0, 0.0]}  # the elbow, away from the shelf
    - {kind: potential-field, weight: [1.0, 1.0, 1.0, 0.0, 0.0, 0.0]}  # the wrist centre
    - kind: pose
      goal: [0.80, -0.05, 0.52]
      orientation: {rpy: [0.0, pi/2, 0.0]}
      weight: [1.0, 0.1]
      schedule: inverse-distance
  solver: {lambda0: 100.0, tol: 1.0e-3}
