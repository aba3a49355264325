# The five-joint planar manipulator of Fig. 1 / Table II: 0.4 m links, |θj| <= π (Sec. III-C, IV-D.2).
name: planar5
urdf: planar5.urdf   # the same chain for the pytorch-kinematics backend
links:
  - {length: 0.4, mass: 1.0, com: 0.2, inertia: 0.013333, limits: [-pi, pi]}
  - {length: 0.4, mass: 1.0, com: 0.2, inertia: 0.013333, limits: [-pi, pi]}
  - {length: 0.4, mass: 1.0, com: 0.2, inertia: 0.013333, limits: [-pi, pi]}
  - {length: 0.4, mass: 1.0, com: 0.2, inertia: 0.013333, limits: [-pi, pi]}
  - {length: 0.4, mass: 1.0, com: 0.2, inertia: 0.013333, limits: [-pi, pi]}
