# Fig. 10(a): obstacle avoidance with all joints working. The start and goal of Fig. 8 (θ(0) = 0.3
# rad at every joint, G = (-0.2, 0.6) m) with three circles placed across the path that Fig. 8(a)'s
# motion sweeps: without the obstacle terms (generation.field.gain=0) links 3-5 cut through two of
# them; with them the arm bends around and reaches G, every link clear by about 0.1 m.
#
# Every subsystem plans from its own point only (vanet.planning.field): the nine virtual end-points of
# Fig. 8(c) (middle of every link, every joint but the first) step away from the obstacles they
# sense within the influence distance; the actual end-effector composes the direction toward G with
# the direction away from the obstacles, W = w/|G - X| (Fig. 8's schedule).
name: fig10a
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
