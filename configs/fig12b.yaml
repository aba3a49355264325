# Fig. 12(b) (Sec. IV-D.1): as Fig. 12(a) with the joint-displacement potential Q2 (47), ε2 = 1.
# W^1, B^1, X_s, X*, θ(0) and ε are the paper's. Chosen here (the paper shows them only in the
# missing figure): μ = γ(q) with γ_max = 100, q(0) = 0.1 and α = 0.03 γ'(q), so that μ starts large
# enough to hold joint 3 away from its stop and then decays (μ̇ = −0.03 γ'|δ|/Q) until the
# end-effector reaches the goal; gravity, stops and the final time as in Fig. 12(a).
name: fig12b
arm: arms/planar3_table1.yaml
theta0: [2.967146, -2.792473, -1.091282]
points: [end-effector]
control:
  subsystems:
    - {target: [0.0, 1.5], weight: [300.0, 100.0], damping: [120.0, 160.0, 7.0]}
  potential: {name: joint-displacement, epsilon: 1.0}
  multiplier: {gamma_max: 100.0, q0: 0.1, alpha: 0.03, scaled: true}
  gravity: 9.80665
  stops: {stiffness: 2000.0, damping: 200.0}
  integrator: {name: dopri5, dt: 0.001, rtol: 1.0e-6, atol: 1.0e-8}
  t_final: 30.0
  record_dt: 0.01
