# A batch on the 7-DOF KUKA iiwa 14 (docs/spatial.md): 64 random reachable goals (flange positions
# of postures uniform within the joint limits), the flange alone, stopping at 1 mm. λ(0) = 100:
# with the default 10, goals within ~3 cm of full stretch end `stationary` 1-40 mm short (the
# posture term of V (9) balances the weak pull there, docs/spatial.md); 100 reaches all of them.
name: iiwa14_random
arm: arms/iiwa14.yaml
points: [end-effector]
theta0: [0.0, 0.5, 0.0, -1.2, 0.0, 0.8, 0.0]
generation:
  network: exact
  planners:
    - {kind: goal, goal: [0.5, 0.0, 0.5], weight: 1.0, schedule: inverse-distance}
  random_goals: 64
  seed: 0
  solver: {lambda0: 100.0, tol: 1.0e-3}
