# Generation on a spatial 7-DOF arm (beyond the paper, docs/spatial.md): the KUKA iiwa 14 brings its
# flange to G while a virtual arm ending at the elbow (joint 4) keeps the elbow up. θ(0) has the
# elbow swivelled to the side (θ3 = 1.4 rad); the elbow's target is the top of its swivel circle
# about the shoulder-wrist line for this G (reachable: the posture [0.5, 0.9, 0, -1.4, 0.3, 0.7, 0]
# has both points there). With the end-effector alone the elbow stays low and to the side (z 0.55 m
# instead of 0.62 m). Both points use the inverse-distance weights of Fig. 8, positions in metres.
name: iiwa14_generate
arm: arms/iiwa14.yaml
points: [{joint: 4}, end-effector]
theta0: [0.0, 0.6, 1.4, -1.3, 0.0, 0.8, 0.0]
generation:
  network: exact
  planners:
    - {kind: goal, goal: [0.2887, 0.1577, 0.6211], weight: 1.0, schedule: inverse-distance}
    - {kind: goal, goal: [0.5567, 0.3315, 0.2325], weight: 1.0, schedule: inverse-distance}
  solver: {lambda0: 10.0, tol: 1.0e-3}
