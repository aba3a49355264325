# Fig. 6, the other reading of the printed learning rate: plain steepest descent (no momentum term)
# with lr 1e-4, ten times the printed 1.0e-5. Momentum 0.9 at lr 1e-5 (configs/fig6.yaml) moves with
# the same effective step lr/(1 − β) = 1e-4, so "the paper omitted the momentum term" and "the
# printed rate is a ×10 misprint" cannot be told apart from the paper (docs/training.md): both are
# shipped, and the report draws both learning histories.
#   vanet train configs/fig6_lr1e-4.yaml   ->  runs/fig6_lr1e-4/{cumulative,recursive}/
name: fig6_lr1e-4
arm: arms/planar5.yaml
points: [{joint: 2}, {joint: 3}, {joint: 4}, {joint: 5}, end-effector]
compare: [cumulative, recursive]
network:
  init: [0.0, 1.0]
data:
  sampling: grid
  grid: [0.0, 0.5, 1.0, 1.5, 2.0]
training:
  iterations: 100
  lr: 1.0e-4
  momentum: 0.0
  optimizer: sgd
  batch_size: 125
  shuffle: true
  seed: 0
  checkpoint_every: 10
