# Fig. 8(a): the 5-link arm of Fig. 1 (0.4 m links, |θj| <= π) reaches the goal G with its actual
# end-effector alone (n = 1, the redundant case), "by rotating all joints".
#
# θ(0) = 0.3 rad at every joint: a gentle arc (end-effector at (1.13, 1.43) m) that lies inside
# Fig. 9's tight limits on θ4 and θ5, so that all five figures share one start, and that gives every
# joint the same slope ḡ' of the output function (24). G = (-0.2, 0.6) m: 0.63 m from the base, so
# within the 0.8 m reach of joint 3 (Fig. 8(b) sends joint 3 there too), and on the far side of the
# base's vertical from the start, so that every joint has to turn.
#
# W is inversely proportional to the end-effector's distance from G (Sec. III-C.2): W = w/|G - X|,
# floored at min_distance (1e-5 m) so that the error stays smooth at G.
name: fig8a
arm: arms/planar5.yaml
points: [end-effector]
theta0: [0.3, 0.3, 0.3, 0.3, 0.3]
generation:
  network: exact
  planners:
    - {kind: goal, goal: [-0.2, 0.6], weight: 1.0, schedule: inverse-distance}
  solver: {lambda0: 10.0}
