"""Subsystem networks, chosen by name: ``NETWORKS[name]``.

- ``exact``: the arm's kinematics as a network (generation default, Sec. III-C.2).
"""

from vanet.networks.base import KinematicsNetwork
from vanet.networks.exact import ExactNetwork

NETWORKS: dict[str, type[KinematicsNetwork]] = {"exact": ExactNetwork}

__all__ = ["NETWORKS", "ExactNetwork", "KinematicsNetwork"]
