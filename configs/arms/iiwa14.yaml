# KUKA LBR iiwa 14 R820: a spatial 7-DOF arm (beyond the paper; see docs/spatial.md).
# Kinematics from the published link offsets (base->shoulder 0.36 m, shoulder->elbow 0.42 m,
# elbow->wrist 0.40 m, wrist->flange 0.126 m); axes z, y, z, -y, z, y, z; limits ±170°, ±120°,
# ±170°, ±120°, ±170°, ±120°, ±175° — all in vanet/assets/iiwa14.urdf. No planar links: task
# coordinates are the points' positions (x, y, z) in the base frame [m], l = 3.
name: iiwa14
backend: urdf
urdf: iiwa14.urdf
