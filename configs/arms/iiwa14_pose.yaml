# KUKA LBR iiwa 14 R820 with pose task coordinates (beyond the paper; see docs/spatial.md).
# KUKA LBR iiwa 14 R820 with pose task coordinates: (x, y, z) [m] and the rotation vector
# (φx, φy, φz) = log R [rad] of each point's frame in the base frame, l = 6 (docs/spatial.md).
name: iiwa14
backend: urdf
urdf: iiwa14.urdf
orientation: true
