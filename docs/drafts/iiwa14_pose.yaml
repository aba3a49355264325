# DRAFT for phase 2 of issue #16 — not loaded by vanet yet (it needs the `pose` planner kind and the
# pose error of vanet/pose.py in the generation flow; see docs/spatial.md, "Wiring"). Move it to
# configs/ when wired (`arm:` reads configs/arms/iiwa14_pose.yaml, which loads today).
#
# The KUKA iiwa 14 brings its flange to a full pose (position and orientation) while a virtual arm
# ending at the elbow (joint 4) prefers to keep the elbow where it starts. Pose task coordinates,
# l = 6: (x, y, z) [m] and the rotation vector (φx, φy, φz) = log R [rad] of the point's frame. The
# flange's goal is the pose of the posture [0.6, 0.9, -0.4, -1.1, 0.7, 1.0, -0.5] rad (reachable),
# 0.36 m and 42° away from θ(0). The elbow's position alone is weighted (its orientation weight is
# zero): pose end-effector + elbow position = 6 + 3 > 7 joints, over-constrained, so the hold is a
# preference (not required) that picks the swivel of the elbow about the shoulder-wrist line.
# Measured with vanet.pose.PoseNetwork on today's generator: converged in 35 steps, 0.0005 mm and
# 0.006° from the goal, the elbow 17.28 cm from its start. For this goal the hold adds nothing: the
# nearest point of the elbow's swivel circle is 17.27 cm away, where the posture term of V (9)
# already puts it with the end-effector alone (34 steps); a hold of weight 20 stalls 12 cm short.
name: iiwa14_pose
arm: arms/iiwa14_pose.yaml
points: [{joint: 4}, end-effector]
theta0: [0.0, 0.5, 0.0, -1.2, 0.0, 0.8, 0.0]
generation:
  network: exact
  planners:
    - {kind: hold, weight: [0.1, 0.1, 0.1, 0.0, 0.0, 0.0]}
    # goal: position [m] and orientation (one of rpy [rad] (URDF convention), quaternion (x, y, z, w)
    # or rotvec [rad]); weight: (w_p [N/m], w_R [N·m/rad]), each divided by its own distance
    - kind: pose
      goal: [0.654515, 0.309821, 0.359784]
      orientation: {quaternion: [-0.26667959, 0.94481741, 0.14710968, 0.12066813]}
      weight: [1.0, 0.1]
      schedule: inverse-distance
  solver: {lambda0: 100.0, tol: 1.0e-3}
# Time law of the generated path (vanet/timing.py): velocity limits from the URDF, acceleration
# limits given; writes trajectory.json (ROS JointTrajectory) and trajectory.csv beside trajectory.npz.
timing: {acceleration: 2.0, subdivide: 4}
