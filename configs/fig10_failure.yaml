# Beyond the paper: a joint that fails during the motion. The scene of fig10a.yaml (all joints working
# at the start); joint 3 fails at s = 1.0, about a quarter of the way, and is clamped by (26) from then
# on. Nothing else changes: the other subsystems go on with the same networks and equations and
# still bring the end-effector to G around the obstacles.
name: fig10_failure
arm: arms/planar5.yaml
points:
  - {midpoint: 1}
  - {joint: 2}
  - {midpoint: 2}
  - {joint: 3}
  - {midpoint: 3}
  - {joint: 4}
  - {midpoint: 4}
  - {joint: 5}
  - {midpoint: 5}
  - end-effector
theta0: [0.3, 0.3, 0.3, 0.3, 0.3]
generation:
  network: exact
  failures: {"3": 1.0}
  obstacles:
    - {type: circle, center: [0.12, 1.02], radius: 0.14}
    - {type: circle, center: [0.2, 0.47], radius: 0.12}
    - {type: circle, center: [0.75, 1.32], radius: 0.14}
  field: {influence: 0.15, gain: 3.0, step: 0.05}
  planners:
    - {kind: potential-field}
    - {kind: potential-field}
    - {kind: potential-field}
    - {kind: potential-field}
    - {kind: potential-field}
    - {kind: potential-field}
    - {kind: potential-field}
    - {kind: potential-field}
    - {kind: potential-field}
    - {kind: potential-field, goal: [-0.2, 0.6], weight: 1.0, schedule: inverse-distance}
  solver: {lambda0: 10.0}
