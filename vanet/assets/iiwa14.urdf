<?xml version="1.0"?>
<!--
  KUKA LBR iiwa 14 R820, written for vanet from its published kinematic parameters:
  base->shoulder 0.36 m, shoulder->elbow 0.42 m, elbow->wrist 0.40 m, wrist->flange 0.126 m.
  Joint frame origins lie on the arm axis at z = 0.1575, 0.36, 0.5645, 0.78, 0.9645, 1.18 and
  1.261 m, the flange (frame end_effector) at z = 1.306 m when the arm stands stretched upward.

  Convention: every frame is parallel to the base frame at theta = 0 (all origin rpy are zero);
  joint axes, in the joint frame, are z, y, z, -y, z, y, z (A1..A7); a positive angle turns
  the child link right-handedly about the stated axis. The -y of A4 makes it bend opposite to
  A2 and A6 for a positive angle, as on the robot.
  Limits: +-170, +-120, +-170, +-120, +-170, +-120, +-175 deg; efforts [N m] and velocities
  [deg/s converted to rad/s] are the data-sheet values of the R820.

  Inertial data are APPROXIMATE, for dynamics experiments only (kinematics never uses them):
  link masses and moments of the magnitude used in open iiwa 14 models (e.g. Drake's
  iiwa14 description), with each centre of mass put on the arm axis at the middle of its
  segment and the inertia tensor taken diagonal in the link frame (smallest moment about the
  long axis z). They are not KUKA data.
-->
<robot name="iiwa14">
  <link name="base">
    <inertial>
      <origin xyz="0 0 0.07" rpy="0 0 0"/>
      <mass value="5.0"/>
      <inertia ixx="0.05" ixy="0" ixz="0" iyy="0.06" iyz="0" izz="0.03"/>
    </inertial>
  </link>
  <joint name="joint1" type="revolute">
    <parent link="base"/>
    <child link="link1"/>
    <origin xyz="0 0 0.1575" rpy="0 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-2.9670597283903604" upper="2.9670597283903604" effort="320" velocity="1.483530"/>
  </joint>
  <link name="link1">
    <inertial>
      <origin xyz="0 0 0.10125" rpy="0 0 0"/>
      <mass value="5.76"/>
      <inertia ixx="0.033" ixy="0" ixz="0" iyy="0.033" iyz="0" izz="0.0123"/>
    </inertial>
  </link>
  <joint name="joint2" type="revolute">
    <parent link="link1"/>
    <child link="link2"/>
    <origin xyz="0 0 0.2025" rpy="0 0 0"/>
    <axis xyz="0 1 0"/>
    <limit lower="-2.0943951023931953" upper="2.0943951023931953" effort="320" velocity="1.483530"/>
  </joint>
  <link name="link2">
    <inertial>
      <origin xyz="0 0 0.10225" rpy="0 0 0"/>
      <mass value="6.35"/>
      <inertia ixx="0.0305" ixy="0" ixz="0" iyy="0.0305" iyz="0" izz="0.011"/>
    </inertial>
  </link>
  <joint name="joint3" type="revolute">
    <parent link="link2"/>
    <child link="link3"/>
    <origin xyz="0 0 0.2045" rpy="0 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-2.9670597283903604" upper="2.9670597283903604" effort="176" velocity="1.745329"/>
  </joint>
  <link name="link3">
    <inertial>
      <origin xyz="0 0 0.10775" rpy="0 0 0"/>
      <mass value="3.5"/>
      <inertia ixx="0.025" ixy="0" ixz="0" iyy="0.025" iyz="0" izz="0.0076"/>
    </inertial>
  </link>
  <joint name="joint4" type="revolute">
    <parent link="link3"/>
    <child link="link4"/>
    <origin xyz="0 0 0.2155" rpy="0 0 0"/>
    <axis xyz="0 -1 0"/>
    <limit lower="-2.0943951023931953" upper="2.0943951023931953" effort="176" velocity="1.308997"/>
  </joint>
  <link name="link4">
    <inertial>
      <origin xyz="0 0 0.09225" rpy="0 0 0"/>
      <mass value="3.5"/>
      <inertia ixx="0.017" ixy="0" ixz="0" iyy="0.017" iyz="0" izz="0.006"/>
    </inertial>
  </link>
  <joint name="joint5" type="revolute">
    <parent link="link4"/>
    <child link="link5"/>
    <origin xyz="0 0 0.1845" rpy="0 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-2.9670597283903604" upper="2.9670597283903604" effort="110" velocity="2.268928"/>
  </joint>
  <link name="link5">
    <inertial>
      <origin xyz="0 0 0.10775" rpy="0 0 0"/>
      <mass value="3.5"/>
      <inertia ixx="0.01" ixy="0" ixz="0" iyy="0.01" iyz="0" izz="0.00449"/>
    </inertial>
  </link>
  <joint name="joint6" type="revolute">
    <parent link="link5"/>
    <child link="link6"/>
    <origin xyz="0 0 0.2155" rpy="0 0 0"/>
    <axis xyz="0 1 0"/>
    <limit lower="-2.0943951023931953" upper="2.0943951023931953" effort="40" velocity="2.356194"/>
  </joint>
  <link name="link6">
    <inertial>
      <origin xyz="0 0 0.0405" rpy="0 0 0"/>
      <mass value="1.8"/>
      <inertia ixx="0.0049" ixy="0" ixz="0" iyy="0.0049" iyz="0" izz="0.0036"/>
    </inertial>
  </link>
  <joint name="joint7" type="revolute">
    <parent link="link6"/>
    <child link="link7"/>
    <origin xyz="0 0 0.081" rpy="0 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-3.0543261909900767" upper="3.0543261909900767" effort="40" velocity="2.356194"/>
  </joint>
  <link name="link7">
    <inertial>
      <origin xyz="0 0 0.0225" rpy="0 0 0"/>
      <mass value="1.2"/>
      <inertia ixx="0.001" ixy="0" ixz="0" iyy="0.001" iyz="0" izz="0.001"/>
    </inertial>
  </link>
  <joint name="end_effector_joint" type="fixed">
    <parent link="link7"/>
    <child link="end_effector"/>
    <origin xyz="0 0 0.045" rpy="0 0 0"/>
  </joint>
  <!-- the media flange -->
  <link name="end_effector"/>
</robot>
