# Fig. 10(c): the scene of fig10a.yaml (three circles across the path of Fig. 8(a)'s motion, the
# start and goal of Fig. 8) with the first and second joints fixed (26) at θ(0), as if they had
# failed; joints 3-5 still reach G around the obstacles.
name: fig10c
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
  fixed: [1, 2]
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
