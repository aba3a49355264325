"""Kinematic models of the actual arm: analytic planar arms and URDF chains."""

from vanet.arms.link import Link
from vanet.arms.planar import PlanarArm

__all__ = ["Link", "PlanarArm"]
