# Fig. 14(a) (Sec. IV-D.2): the Table II arm with a virtual arm on joint 3 (n = 2); the virtual
# end-point and the actual end-effector have the same goal G. γ_max = 50, q(0) = 0.1 and
# α = 1e-7 γ'(q) are the paper's. Chosen here (not printed in the paper; the report also runs a
# family of random scenes of this kind): θ(0), G, W^i = 200 N/m, B^i, and the potential Q1 = ε (the
# figure is about the virtual arms, and with Q1 the rest point has δ = 0, (44)).
# Chosen here by the one rule of docs/reproduction.md for every Sec. IV figure (the paper prints
# these settings only for Fig. 14, or not at all): μ = γ(q) of Fig. 14 (γ_max = 50, q(0) = 0.1,
# α = 1e-7 γ'(q)), the paper's plant with no joint stops (`stops: null`; stops are vanet's option,
# docs/control.md), gravity compensated in the vertical plane (the closed loop (38) does not depend
# on it), dopri5 at rtol 1e-6, and a run until the arm is at rest (max|θ̇_j| < 1e-4 rad/s and
# |δ| < 1e-4 N m: the equilibrium θ̇ = 0, δ = 0 of (43)) or t = 30 s, whichever comes first.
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
  stops: null
  integrator: {name: dopri5, dt: 0.001, rtol: 1.0e-6, atol: 1.0e-8}
  t_final: 30.0
  rest_velocity: 1.0e-4
  rest_delta: 1.0e-4
  record_dt: 0.01
