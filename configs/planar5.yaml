# The 5-link arm of Fig. 1 with the paper's training set of virtual points: joints 2-5 and the
# actual end-effector (n = 5, Sec. III-C.1).
arm: arms/planar5.yaml
points:
  - {joint: 2}
  - {joint: 3}
  - {joint: 4}
  - {joint: 5}
  - end-effector
theta0: [0.5, 0.5, 0.5, 0.5, 0.5]
