# Fig. 12(a) (Sec. IV-D.1): the Table I arm without virtual arms (n = 1), potential Q1 = ε1 (46),
# i.e. the feedback control of Takegaki and Arimoto. W^1, B^1, X_s, X*, θ(0) and ε are the paper's.
# Chosen here (the paper shows them only in the missing figure): the vertical plane with gravity
# compensated (the closed loop (38) does not depend on it), mechanical stops at |θ_j| = π (the
# joint range the paper uses throughout; joint 3 comes to rest against its stop, which is the
# "overlap" of links 2 and 3 the paper reports, see docs/control.md), μ as in Fig. 14 (it does not
# act through Q1) and a final time of 30 s.
name: fig12a
arm: arms/planar3_table1.yaml
theta0: [2.967146, -2.792473, -1.091282]
points: [end-effector]
control:
  subsystems:
    - {target: [0.0, 1.5], weight: [300.0, 100.0], damping: [120.0, 160.0, 7.0]}
  potential: {name: constant, epsilon: 1.0}
  multiplier: {gamma_max: 50.0, q0: 0.1, alpha: 1.0e-7, scaled: true}
  gravity: 9.80665
  stops: {stiffness: 2000.0, damping: 200.0}
  integrator: {name: dopri5, dt: 0.001, rtol: 1.0e-6, atol: 1.0e-8}
  t_final: 30.0
  record_dt: 0.01
