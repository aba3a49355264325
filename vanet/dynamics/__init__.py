"""The plants: rigid-body dynamics (27) of the arm that the control of Sec. IV drives.

:mod:`~vanet.dynamics.planar_dynamics` (closed-form planar arms, Tables I and II, and the joint
stops), :mod:`~vanet.dynamics.chain_dynamics` (any URDF chain: CRBA and RNEA),
:mod:`~vanet.dynamics.chain_points` (points and Jacobians read off the plant's frames),
:mod:`~vanet.dynamics.mujoco_plant` (MuJoCo as an alternative plant, extra ``[mujoco]``). Only the
planar plant is imported with this package (the URDF chains need pytorch-kinematics).
"""

from vanet.dynamics.planar_dynamics import STANDARD_GRAVITY, JointStops, PlanarDynamics

__all__ = ["STANDARD_GRAVITY", "JointStops", "PlanarDynamics"]
