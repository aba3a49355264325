# Fig. 14(c) (Sec. IV-D.2): the same nine virtual arms as Fig. 14(b) are pulled to the base of the arm (target:
# base) while the end-effector goes to G.
# γ_max = 50, q(0) = 0.1 and α = 1e-7 γ'(q) are the paper's. Chosen here (not printed in the
# paper): θ(0) and G as in Fig. 14(a), W = 10 N/m for each virtual point and 200 N/m for the
# end-effector (the virtual points yield to the end-effector), B^i, Q1 = ε, gravity compensated in
# the vertical plane, stops at |θ_j| = π, a final time of 20 s.
name: fig14c
arm: arms/planar5.yaml
theta0: [-0.5, 0.4, 0.4, 0.4, 0.4]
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
control:
  subsystems:
    - &virtual {target: base, weight: [10.0, 10.0], damping: [0.5, 0.4, 0.3, 0.2, 0.1]}
    - *virtual
    - *virtual
    - *virtual
    - *virtual
    - *virtual
    - *virtual
    - *virtual
    - *virtual
    - {target: [0.3, 0.6], weight: [200.0, 200.0], damping: [8.0, 6.0, 4.0, 2.5, 1.0]}
  potential: {name: constant, epsilon: 1.0}
  multiplier: {gamma_max: 50.0, q0: 0.1, alpha: 1.0e-7, scaled: true}
  gravity: 9.80665
  stops: {stiffness: 2000.0, damping: 200.0}
  integrator: {name: dopri5, dt: 0.001, rtol: 1.0e-6, atol: 1.0e-8}
  t_final: 20.0
  record_dt: 0.01
