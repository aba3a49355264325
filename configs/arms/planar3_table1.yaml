# The three-joint planar manipulator of Table I (Sec. IV-D.1, Fig. 12).
name: planar3_table1
urdf: planar3_table1.urdf   # the same chain for the pytorch-kinematics backend
links:
  - {length: 0.8, mass: 1.0, com: 0.4, inertia: 0.053333}
  - {length: 1.5, mass: 1.2, com: 0.75, inertia: 0.225}
  - {length: 0.5, mass: 0.5, com: 0.25, inertia: 0.0104166}
