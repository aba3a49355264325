"""Subsystem networks, chosen by name: ``NETWORKS[name]``.

- ``exact``: the arm's kinematics as a network (generation default, Sec. III-C.2).
- ``spatial``: learnable link offsets on rotations about a URDF chain's axes (Fig. 5 in 3-D).
"""

from vanet.networks.base import KinematicsNetwork
from vanet.networks.exact import ExactNetwork
from vanet.networks.spatial import SpatialNetwork

NETWORKS: dict[str, type[KinematicsNetwork]] = {"exact": ExactNetwork, "spatial": SpatialNetwork}

__all__ = ["NETWORKS", "ExactNetwork", "KinematicsNetwork", "SpatialNetwork"]
