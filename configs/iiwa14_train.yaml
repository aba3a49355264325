# Training mode on a spatial arm (beyond the paper, docs/spatial.md): the Fig. 3 multilayer network
# (linear input/output units, sigmoid hidden units) learns the kinematics of seven subsystems of the
# KUKA iiwa 14 -- virtual arms with their end-points on joints 2-7 and the flange -- from random
# postures with every joint uniform in [-1, 1] rad (a 2 rad span per joint, as the paper's grid
# [0, 2] rad), l = 3 task coordinates (x, y, z) [m] per subsystem. Over the full joint ranges the
# same network and budget give ~10x the error (docs/spatial.md).
#   vanet train configs/iiwa14_train.yaml   ->  runs/iiwa14_train/ (checkpoint, TensorBoard, curve)
name: iiwa14_train
arm: arms/iiwa14.yaml
points: [{joint: 2}, {joint: 3}, {joint: 4}, {joint: 5}, {joint: 6}, {joint: 7}, end-effector]
network:
  kind: mlp
  hidden: [128, 128]
data:
  sampling: random
  samples: 20000
  range: [-1.0, 1.0]       # [rad], every joint
  validation: 2000         # held-out postures, uniform over the same range
  seed: 0
training:
  iterations: 200
  lr: 3.0e-3               # Adam's step size
  optimizer: adam
  schedule: cosine
  batch_size: 256
  shuffle: true
  seed: 0
  dtype: float32
  checkpoint_every: 20
