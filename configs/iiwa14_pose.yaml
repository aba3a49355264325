# A pose goal on the KUKA iiwa 14 (beyond the paper; docs/spatial.md): the flange brings its frame to
# a full pose (position and orientation) while a virtual arm ending at the elbow (joint 4) prefers
# to keep the elbow where it starts. Pose task coordinates, l = 6 (configs/arms/iiwa14_pose.yaml):
# (x, y, z) [m] and the rotation vector (φx, φy, φz) = log R [rad] of each point's frame; the flow
# measures the orientation error as log(Rᵀ R*) (vanet.generation.pose), never a difference of rotation vectors.
#
# The flange's goal is the pose of the posture [0.6, 0.9, -0.4, -1.1, 0.7, 1.0, -0.5] rad
# (reachable), 0.36 m and 42° away from θ(0). The elbow's position alone is weighted (orientation
# weight zero): pose end-effector + elbow position = 6 + 3 > 7 joints, over-constrained
# (`vanet info` counts the controlled coordinates), so the hold is a preference (not required) that
# picks the elbow's swivel about the shoulder-wrist line. Converges in 35 steps, 0.0005 mm and
# 0.006° from the goal, the elbow 17 cm from its start (the nearest point of its swivel circle).
name: iiwa14_pose
arm: arms/iiwa14_pose.yaml
points: [{joint: 4}, end-effector]
theta0: [0.0, 0.5, 0.0, -1.2, 0.0, 0.8, 0.0]
generation:
  network: exact
  planners:
    - {kind: hold, weight: [0.1, 0.0]}   # (w_p [N/m], w_R [N·m/rad]): the elbow's position only
    # goal: position [m]; orientation: one of rpy [rad] (URDF convention), quaternion (x, y, z, w)
    # or rotvec [rad]; weight: (w_p [N/m], w_R [N·m/rad]), each divided by its own distance
    - kind: pose
      goal: [0.654515, 0.309821, 0.359784]
      orientation: {quaternion: [-0.26667959, 0.94481741, 0.14710968, 0.12066813]}
      weight: [1.0, 0.1]
      schedule: inverse-distance
  solver: {lambda0: 100.0, tol: 1.0e-3}
# The time law of the generated path (vanet.timing.topp, TOPP-RA; the optional extra [timing]): velocity
# limits from the URDF's <limit velocity>, acceleration limits given [rad/s²]; writes t, θ, θ̇, θ̈
# into trajectory.npz, joint_trajectory.json (a ROS JointTrajectory) and joint_trajectory.csv.
timing: {acceleration: 2.0, subdivide: 4}
