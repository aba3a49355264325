# Fig. 12(c) (Sec. IV-D.1): as Fig. 12(a) with the manipulability measure Q3 (48), ε3 = 1,
# maximised (the paper flips the sign of ∂Q/∂θ; vanet's "manipulability" potential is the positive
# Q = w̄ + ε3 − √det(J Jᵀ) with the same gradient, which keeps (43): docs/control.md).
# W^1, B^1, X_s, X*, θ(0) and ε are the paper's. Chosen here (the paper shows them only in the
# missing figure): μ = γ(q) with γ_max = 200 and q(0) = 3, where the sigmoid is saturated, so that
# μ ≈ 190 holds joint 3 away from its stop while q falls (α = 0.3 γ'(q), q̇ = −0.3 |δ|/Q), then μ
# decays and the end-effector reaches the goal; gravity, stops and the final time as in Fig. 12(a).
name: fig12c
arm: arms/planar3_table1.yaml
theta0: [2.967146, -2.792473, -1.091282]
points: [end-effector]
control:
  subsystems:
    - {target: [0.0, 1.5], weight: [300.0, 100.0], damping: [120.0, 160.0, 7.0]}
  potential: {name: manipulability, epsilon: 1.0}
  multiplier: {gamma_max: 200.0, q0: 3.0, alpha: 0.3, scaled: true}
  gravity: 9.80665
  stops: {stiffness: 2000.0, damping: 200.0}
  integrator: {name: dopri5, dt: 0.001, rtol: 1.0e-6, atol: 1.0e-8}
  t_final: 30.0
  record_dt: 0.01
