# Fig. 9: Fig. 8(a) with the fourth and fifth joints restricted to |θ4| <= π/6 and |θ5| <= π/9 (all
# other |θj| <= π). The output function (24) keeps every joint inside its range at every step, and
# the end-effector still reaches G using the redundant joints (in Fig. 8(a) θ4 and θ5 end near 1.08
# and 0.80 rad, far outside these ranges). θ(0) = 0.3 rad at every joint lies inside the ranges
# (0.3 < π/9 = 0.349); G as in fig8a.yaml.
name: fig9
arm:
  name: planar5-restricted
  links:
    - {length: 0.4, mass: 1.0, com: 0.2, inertia: 0.013333, limits: [-pi, pi]}
    - {length: 0.4, mass: 1.0, com: 0.2, inertia: 0.013333, limits: [-pi, pi]}
    - {length: 0.4, mass: 1.0, com: 0.2, inertia: 0.013333, limits: [-pi, pi]}
    - {length: 0.4, mass: 1.0, com: 0.2, inertia: 0.013333, limits: [-pi/6, pi/6]}
    - {length: 0.4, mass: 1.0, com: 0.2, inertia: 0.013333, limits: [-pi/9, pi/9]}
points: [end-effector]
theta0: [0.3, 0.3, 0.3, 0.3, 0.3]
generation:
  network: exact
  planners:
    - {kind: goal, goal: [-0.2, 0.6], weight: 1.0, schedule: inverse-distance}
  solver: {lambda0: 10.0}
