# Fig. 8(b): as Fig. 8(a), plus a virtual arm whose end-point is the third joint (n = 2, still
# redundant: 4 task coordinates, 5 joints); both the third joint and the end-effector are sent to
# the same goal G. With joint 3 at G, links 3-5 must close a loop: the equilateral triangle with
# θ4 = θ5 = 2π/3. θ(0) and G as in fig8a.yaml (G is 0.63 m from the base, joint 3 reaches 0.8 m).
name: fig8b
arm: arms/planar5.yaml
points: [{joint: 3}, end-effector]
theta0: [0.3, 0.3, 0.3, 0.3, 0.3]
generation:
  network: exact
  planners:
    - {kind: goal, goal: [-0.2, 0.6], weight: 1.0, schedule: inverse-distance}
    - {kind: goal, goal: [-0.2, 0.6], weight: 1.0, schedule: inverse-distance}
  solver: {lambda0: 10.0}
