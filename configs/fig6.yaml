# Fig. 6: learning histories of the Fig. 5(a) (solid) and Fig. 5(b) (dashed) networks with the same
# settings (those of configs/train.yaml: the paper's, see docs/training.md), E_v on a log axis.
#   vanet train configs/fig6.yaml   ->  runs/fig6/{cumulative,recursive}/, runs/fig6/learning_curves.png
name: fig6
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
  lr: 1.0e-5
  momentum: 0.9
  optimizer: sgd
  batch_size: 125
  shuffle: true
  seed: 0
  checkpoint_every: 10
