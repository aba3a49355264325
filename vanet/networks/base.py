"""The contract every subsystem network keeps: θ in, every held virtual end-point out."""

from __future__ import annotations

from collections.abc import Sequence

import torch
from torch import nn

from vanet.virtual import VirtualPoint


class KinematicsNetwork(nn.Module):
    """Networks of a set of subsystems: ``forward(θ) -> X_v``, ``(B, m) -> (B, n, l)``.

    Output k is subsystem k's virtual end-point o^k (Fig. 3: m input units, l output units per
    subsystem). A network holds one or more subsystems; :meth:`select` returns a network that holds
    only some of them (what one process owns when subsystems are distributed).

    Attributes:
        points: The virtual end-points of the held subsystems, in output order.
        n_joints: m, the number of inputs.
        task_dim: l, the number of outputs per subsystem.
    """

    #: Registry name, also stored in checkpoints.
    kind: str = ""

    def __init__(self, points: Sequence[VirtualPoint], n_joints: int, task_dim: int):
        super().__init__()
        self.points = tuple(points)
        self.n_joints = n_joints
        self.task_dim = task_dim

    @property
    def n_points(self) -> int:
        """n, the number of subsystems held."""
        return len(self.points)

    def select(self, indices: Sequence[int]) -> KinematicsNetwork:
        """A network holding only subsystems ``indices`` (in that order)."""
        raise NotImplementedError

    def forward(self, theta: torch.Tensor) -> torch.Tensor:  # pragma: no cover - abstract
        """``(B, m) -> (B, n, l)``."""
        raise NotImplementedError
