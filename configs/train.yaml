# Training mode, Sec. III-C.1: the Fig. 5(b) network (eqs. (22)/(23)) learns the kinematics of the
# five subsystems of the 5-link arm of Fig. 1 -- four virtual arms with their end-points on joints
# 2-5 and the actual end-effector -- from the 5^5 = 3125 postures θ_j ∈ {0, 0.5, 1.0, 1.5, 2.0} rad.
# The paper's settings: initial weights uniform in [0, 1], learning rate 1.0e-5, 100 iterations.
# "Learning rate" is per pattern (gradient of E_v summed over each mini-batch), with the
# generalised delta rule's momentum 0.9, which the paper does not print: without it the printed
# rate leaves the weights 0.03-0.2 m off after 100 iterations (docs/training.md).
name: train
arm: arms/planar5.yaml
points: [{joint: 2}, {joint: 3}, {joint: 4}, {joint: 5}, end-effector]
network:
  kind: recursive          # Fig. 5(b); cumulative = Fig. 5(a), mlp = Fig. 3
  init: [0.0, 1.0]         # initial weights uniform in [0, 1] [m]
data:
  sampling: grid
  grid: [0.0, 0.5, 1.0, 1.5, 2.0]
training:
  iterations: 100
  lr: 1.0e-5               # per pattern
  momentum: 0.9
  optimizer: sgd
  batch_size: 125          # 25 updates per iteration; follows per-pattern updates (docs/training.md)
  shuffle: true
  seed: 0
  dtype: float64
  checkpoint_every: 10
