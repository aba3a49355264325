"""Subsystem networks, chosen by name: ``NETWORKS[name]``, and :func:`build` for the trainable ones.

- ``exact``: the arm's kinematics as a network (generation default, Sec. III-C.2).
- ``spatial``: learnable link offsets on rotations about a URDF chain's axes (Fig. 5 in 3-D).
- ``mlp``: the multilayer network of Fig. 3 (sigmoid hidden units), one per subsystem.
- ``cumulative``: Fig. 5(a), eqs. (20)/(21): each subsystem's own link-length weights.
- ``recursive``: Fig. 5(b), eqs. (22)/(23): each point builds on the previous one's output.
"""

from __future__ import annotations

from collections.abc import Sequence

import torch

from vanet.arms.virtual import VirtualPoint
from vanet.errors import ArmArgumentError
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

#: The kinds :func:`build` makes: the networks the training mode learns.
TRAINABLE = ("mlp", "cumulative", "recursive")


def build(
    kind: str,
    points: Sequence[VirtualPoint],
    n_joints: int,
    task_dim: int,
    *,
    init: tuple[float, float] = (0.0, 1.0),
    hidden: Sequence[int] = (64, 64),
    domain: torch.Tensor | None = None,
    generator: torch.Generator | None = None,
    dtype: torch.dtype = torch.float64,
) -> KinematicsNetwork:
    """An untrained network of a :data:`TRAINABLE` kind, initial weights drawn from ``generator``.

    Args:
        kind: ``mlp`` (Fig. 3), ``cumulative`` (Fig. 5(a)) or ``recursive`` (Fig. 5(b)).
        points: The virtual end-points of the subsystems, one output each.
        n_joints: m, the number of inputs.
        task_dim: l, the number of outputs per subsystem.
        init: (low, high) range of the Fig. 5 weights [m].
        hidden: Hidden layer widths of the Fig. 3 network.
        domain: (m, 2) input range the Fig. 3 network scales to [-1, 1] [rad].
        generator: Source of the initial weights.
        dtype: Dtype of the weights.
    """
    if kind == "mlp":
        return MLPNetwork(points, n_joints, task_dim, hidden, domain, generator, dtype)
    if kind in ("cumulative", "recursive"):
        cls = CumulativeNetwork if kind == "cumulative" else RecursiveNetwork
        return cls(points, n_joints, task_dim, init, generator, dtype)
    reason = f"{kind!r} is not trainable (one of {', '.join(TRAINABLE)})"
    raise ArmArgumentError(f"network kind {reason}", "kind", reason)


__all__ = [
    "NETWORKS",
    "TRAINABLE",
    "CumulativeNetwork",
    "ExactNetwork",
    "KinematicsNetwork",
    "MLPNetwork",
    "RecursiveNetwork",
    "SinusoidalNetwork",
    "SpatialNetwork",
    "build",
]
