name: fig6
arm:
  links:
  - length: 0.4
    mass: 1.0
    com: 0.2
    inertia: 0.013333
    limits:
    - -3.141592653589793
    - 3.141592653589793
  - length: 0.4
    mass: 1.0
    com: 0.2
    inertia: 0.013333
    limits:
    - -3.141592653589793
    - 3.141592653589793
  - length: 0.4
    mass: 1.0
    com: 0.2
    inertia: 0.013333
    limits:
    - -3.141592653589793
    - 3.141592653589793
  - length: 0.4
    mass: 1.0
    com: 0.2
    inertia: 0.013333
    limits:
    - -3.141592653589793
    - 3.141592653589793
  - length: 0.4
    mass: 1.0
    com: 0.2
    inertia: 0.013333
    limits:
    - -3.141592653589793
    - 3.141592653589793
  name: planar5
  backend: analytic
  urdf: planar5.urdf
  end: null
  orientation: false
points:
- link: null
  at: 1.0
  joint: 2
  midpoint: null
- link: null
  at: 1.0
  joint: 3
  midpoint: null
- link: null
  at: 1.0
  joint: 4
  midpoint: null
- link: null
  at: 1.0
  joint: 5
  midpoint: null
- link: -1
  at: 1.0
  joint: null
  midpoint: null
theta0: null
network:
  kind: recursive
  init:
  - 0.0
  - 1.0
  hidden:
  - 64
  - 64
data:
  sampling: grid
  grid:
  - 0.0
  - 1.0
  samples: 3125
  range: null
  validation: 0
  seed: 0
training:
  iterations: 1
  lr: 1.0e-05
  momentum: 0.9
  optimizer: sgd
  schedule: constant
  batch_size: 125
  shuffle: true
  seed: 0
  dtype: float64
  checkpoint_every: 1
compare: []
