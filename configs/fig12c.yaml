# Fig. 12(c) (Sec. IV-D.1): as Fig. 12(a) with the manipulability measure Q3 (48), ε3 = 1,
# maximised (the paper flips the sign of ∂Q/∂θ; vanet's "manipulability" potential is the positive
# Q = w̄ + ε3 − √det(J Jᵀ) with the same gradient, which keeps (43): docs/control.md).
# W^1, B^1, X_s, X*, θ(0) and ε are the paper's.
# Chosen here by the one rule of docs/reproduction.md for every Sec. IV figure (the paper prints
# these settings only for Fig. 14, or not at all): μ = γ(q) with Fig. 14's γ_max = 50, q(0) = 0.1
# and a(q) = α₀ γ'(q) with α₀ = 1 (q̇ = −|δ|/Q: μ must be spent at X*, docs/control.md "The μ rule
# of Sec. IV"; Fig. 14's printed α₀ = 1e-7 leaves μ constant), the paper's plant with no joint
# stops (`stops: null`; stops are vanet's option,
# docs/control.md), gravity compensated in the vertical plane (the closed loop (38) does not depend
# on it), dopri5 at rtol 1e-6, and a run until the arm is at rest (max|θ̇_j| < 1e-4 rad/s and
# |δ| < 1e-4 N m: the equilibrium θ̇ = 0, δ = 0 of (43)) or t = 30 s, whichever comes first.
name: fig12c
arm: arms/planar3_table1.yaml
theta0: [2.967146, -2.792473, -1.091282]
points: [end-effector]
control:
  subsystems:
    - {target: [0.0, 1.5], weight: [300.0, 100.0], damping: [120.0, 160.0, 7.0]}
  potential: {name: manipulability, epsilon: 1.0}
  multiplier: {gamma_max: 50.0, q0: 0.1, alpha: 1.0, scaled: true}
  gravity: 9.80665
  stops: null
  integrator: {name: dopri5, dt: 0.001, rtol: 1.0e-6, atol: 1.0e-8}
  t_final: 30.0
  rest_velocity: 1.0e-4
  rest_delta: 1.0e-4
  record_dt: 0.01
