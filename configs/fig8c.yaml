# Fig. 8(c): nine virtual arms (the middle of every link and every joint but the first) that try to
# keep their initial positions, and the actual end-effector sent to G (n = 10: 20 task coordinates
# for 5 joints, the over-constrained case). The end-effector's weight grows as 1/distance (Sec.
# III-C.2) while the nine hold with a constant, smaller weight: the end-effector reaches G and pulls
# the virtual points toward it. The hold points are preferences (not required for convergence); their
# weight 0.1 is the one rule's for every point without a goal in Sec. III (docs/reproduction.md).
# θ(0) and G as in fig8a.yaml.
name: fig8c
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
  planners:
    - {kind: hold, weight: 0.1}
    - {kind: hold, weight: 0.1}
    - {kind: hold, weight: 0.1}
    - {kind: hold, weight: 0.1}
    - {kind: hold, weight: 0.1}
    - {kind: hold, weight: 0.1}
    - {kind: hold, weight: 0.1}
    - {kind: hold, weight: 0.1}
    - {kind: hold, weight: 0.1}
    - {kind: goal, goal: [-0.2, 0.6], weight: 1.0, schedule: inverse-distance}
  solver: {lambda0: 10.0}
