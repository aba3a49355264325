# Fig. 3: one multilayer network per subsystem (m = 5 linear input units, sigmoid hidden layers,
# l = 2 linear output units), trained by error back-propagation on (3) from the paper's 3125 teaching
# postures θ_j ∈ {0, 0.5, 1.0, 1.5, 2.0} rad. The paper gives no settings for it (its experiments use
# Fig. 5); chosen here: two hidden layers of 64 units and Adam (lr 1e-2, cosine schedule, 300
# iterations), which plain steepest descent on sigmoid networks cannot match in this budget
# (docs/training.md). The subsystems are the ten points of Figs. 8(c) and 14(b) (every link's
# midpoint, joints 2-5, the end-effector), so that every generation figure and Fig. 14 can select
# theirs. The network is accurate only over its training range, [0, 2] rad at every joint.
name: fig3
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
network:
  kind: mlp
  hidden: [64, 64]
data:
  sampling: grid
  grid: [0.0, 0.5, 1.0, 1.5, 2.0]
  validation: 1000
training:
  iterations: 300
  lr: 1.0e-2
  optimizer: adam
  schedule: cosine
  batch_size: 125
  shuffle: true
  seed: 0
  dtype: float64
  checkpoint_every: 100
