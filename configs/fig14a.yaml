# Fig. 14(a) (Sec. IV-D.2): the Table II arm with a virtual arm on joint 3 (n = 2); the virtual
# end-point and the actual end-effector have the same goal G. γ_max = 50, q(0) = 0.1 and
# α = 1e-7 γ'(q) are the paper's. Chosen here (not printed in the paper): θ(0), G, W^i, B^i, the
# potential Q1 = ε (the figure is about the virtual arms, and with Q1 the rest point has δ = 0,
# (44)), gravity compensated in the vertical plane, stops at |θ_j| = π, a final time of 20 s.
name: fig14a
arm: arms/planar5.yaml
theta0: [-0.5, 0.4, 0.4, 0.4, 0.4]
points: [{joint: 3}, end-effector]
control:
  subsystems:
    - {target: [0.3, 0.6], weight: [200.0, 200.0], damping: [0.5, 0.4, 0.3, 0.2, 0.1]}
    - {target: [0.3, 0.6], weight: [200.0, 200.0], damping: [8.0, 6.0, 4.0, 2.5, 1.0]}
  potential: {name: constant, epsilon: 1.0}
  multiplier: {gamma_max: 50.0, q0: 0.1, alpha: 1.0e-7, scaled: true}
  gravity: 9.80665
  stops: {stiffness: 2000.0, damping: 200.0}
  integrator: {name: dopri5, dt: 0.001, rtol: 1.0e-6, atol: 1.0e-8}
  t_final: 20.0
  record_dt: 0.01
