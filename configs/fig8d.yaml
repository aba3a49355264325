# Fig. 8(d): the nine virtual arms of Fig. 8(c), each pulled toward the manipulator base, and the
# actual end-effector sent to G (over-constrained). The end-effector reaches G "with the posture that
# seems to be winding around the manipulator base since all virtual end-points move toward it".
# The base pull has the weight of every point without a goal in Sec. III by the one rule of
# docs/reproduction.md (0.1, a tenth of the end-effector's w = 1, as Fig. 8(c)'s hold; the report
# sweeps it). θ(0) and G as in fig8a.yaml.
name: fig8d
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
    - {kind: base, weight: 0.1}
    - {kind: base, weight: 0.1}
    - {kind: base, weight: 0.1}
    - {kind: base, weight: 0.1}
    - {kind: base, weight: 0.1}
    - {kind: base, weight: 0.1}
    - {kind: base, weight: 0.1}
    - {kind: base, weight: 0.1}
    - {kind: base, weight: 0.1}
    - {kind: goal, goal: [-0.2, 0.6], weight: 1.0, schedule: inverse-distance}
  solver: {lambda0: 10.0}
