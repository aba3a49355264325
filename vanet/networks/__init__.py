"""Subsystem networks, chosen by name: ``NETWORKS[name]``.

- ``exact``: the arm's kinematics as a network (generation default, Sec. III-C.2).
- ``spatial``: learnable link offsets on rotations about a URDF chain's axes (Fig. 5 in 3-D).
- ``mlp``: the multilayer network of Fig. 3 (sigmoid hidden units), one per subsystem.
- ``cumulative``: Fig. 5(a), eqs. (20)/(21): each subsystem's own link-length weights.
- ``recursive``: Fig. 5(b), eqs. (22)/(23): each point builds on the previous one's output.
"""

from vanet.networks.base import KinematicsNetwork
from vanet.networks.cumulative import CumulativeNetwork, SinusoidalNetwork
from vanet.networks.exact import ExactNetwork
from vanet.networks.mlp import MLPNetwork
from vanet.networks.recursive import RecursiveNetwork
from vanet.networks.spatial import SpatialNetwork

NETWORKS: dict[str, type[KinematicsNetwork]] = {
    "exact": ExactNetwork,
    "spatial": SpatialNetwork,
    "mlp": MLPNetwork,
    "cumulative": CumulativeNetwork,
    "recursive": RecursiveNetwork,
}

__all__ = [
    "NETWORKS",
    "CumulativeNetwork",
    "ExactNetwork",
    "KinematicsNetwork",
    "MLPNetwork",
    "RecursiveNetwork",
    "SinusoidalNetwork",
    "SpatialNetwork",
]
