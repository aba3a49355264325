# Fig. 8(b) with the networks learned in the training mode instead of the exact kinematics: the
# quick start's main job. `python scripts/train.py` writes runs/train/checkpoint.pt (Fig. 5(b),
# subsystems on joints 2-5 and the end-effector); this run loads it frozen and uses the subsystems of
# joint 3 and of the end-effector, both sent to the same goal G as in Fig. 8(b).
name: fig8b_trained
arm: arms/planar5.yaml
points: [{joint: 3}, end-effector]
theta0: [0.3, 0.3, 0.3, 0.3, 0.3]
generation:
  network: ../runs/train/checkpoint.pt   # relative to this file: runs/ of the repository
  planners:
    - {kind: goal, goal: [-0.2, 0.6], weight: 1.0, schedule: inverse-distance}
    - {kind: goal, goal: [-0.2, 0.6], weight: 1.0, schedule: inverse-distance}
  solver: {lambda0: 10.0}
