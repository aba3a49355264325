# Virtual-arm control on a spatial 7-DOF arm (#15, beyond the paper; the spatial analogue of
# Fig. 14): the KUKA iiwa 14's dynamics from its URDF (CRBA/RNEA, vanet.dynamics.chain_dynamics) under the
# distributed PTP law of Sec. IV. The flange is sent to G while a virtual arm ending at the elbow
# (joint 4) sends the elbow to the top of its swivel circle for this G (iiwa14_generate.yaml's
# elbow target: the posture [0.5, 0.9, 0, -1.4, 0.3, 0.7, 0] has both points there), where
# iiwa14_control.yaml holds it where it starts.
# Chosen here (not from the paper): θ(0) and G (those of iiwa14_generate.yaml), W^i, B^i, Q1 = ε
# (so that the rest point has δ = 0, (44)), gravity along −z compensated, no joint stops, and
# rodas3: the light wrist under its damping is stiff (dopri5 needs ~1,000 steps a second).
name: iiwa14_control_elbow
arm: arms/iiwa14.yaml
points: [{joint: 4}, end-effector]
theta0: [0.0, 0.6, 1.4, -1.3, 0.0, 0.8, 0.0]
control:
  subsystems:
    - {target: [0.2887, 0.1577, 0.6211], weight: [300.0, 300.0, 300.0], damping: [4.0, 4.0, 3.0, 3.0, 1.0, 1.0, 0.5]}
    - {target: [0.5567, 0.3315, 0.2325], weight: [600.0, 600.0, 600.0],
       damping: [20.0, 20.0, 12.0, 12.0, 4.0, 4.0, 2.0]}
  potential: {name: constant, epsilon: 1.0}
  multiplier: {gamma_max: 50.0, q0: 0.1, alpha: 1.0e-7, scaled: true}
  gravity: 9.80665
  stops: null
  integrator: {name: rodas3, dt: 0.001, rtol: 1.0e-5, atol: 1.0e-7}
  t_final: 20.0
  record_dt: 0.01
