"""The contract every subsystem network keeps: θ in, every held virtual end-point out."""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import torch
from torch import nn

from vanet.arms.virtual import VirtualPoint
from vanet.errors import ArmArgumentError


class KinematicsNetwork(nn.Module):
    """Networks of a set of subsystems: ``forward(θ) -> X_v``, ``(B, m) -> (B, n, l)``.

    Output k is subsystem k's virtual end-point o^k (Fig. 3: m input units, l output units per
    subsystem). A network holds one or more subsystems; :meth:`select` returns a network that holds
    only some of them (what one process owns when subsystems are distributed).
    :meth:`points_and_jacobian` is the one call generation and control make: the outputs and their
    input Jacobians J_v^k = ∂o^k/∂θ, by back-propagation here, by closed forms in the structured
    networks.

    Attributes:
        points: The virtual end-points of the held subsystems, in output order.
        n_joints: m, the number of inputs.
        task_dim: l, the number of outputs per subsystem.
    """

    #: Registry name, also stored in checkpoints.
    kind: str = ""
    #: The paper's figure, for plots.
    figure: str = ""

    def __init__(self, points: Sequence[VirtualPoint], n_joints: int, task_dim: int):
        super().__init__()
        for name, value in (("n_joints", n_joints), ("task_dim", task_dim)):
            if isinstance(value, bool) or not isinstance(value, int) or value < 1:
                reason = f"must be an integer >= 1, got {value!r}"
                raise ArmArgumentError(f"{name}: {reason}", name, reason)
        for p in points:
            if not isinstance(p, VirtualPoint):
                reason = f"expected VirtualPoint objects, got {p!r}"
                raise ArmArgumentError(f"points: {reason}", "points", reason)
            if p.link > n_joints:
                reason = f"point on link {p.link} is outside the {n_joints}-link chain"
                raise ArmArgumentError(reason, "points", reason)
        self.points = tuple(points)
        self.n_joints = n_joints
        self.task_dim = task_dim
        self._units: dict = {}

    @property
    def n_points(self) -> int:
        """n, the number of subsystems held."""
        return len(self.points)

    def arguments(self) -> dict[str, Any]:
        """The constructor arguments that rebuild this network, as plain data.

        ``points`` as [link, at] pairs and ``dtype`` by name (``float64``);
        :func:`vanet.networks.persistence.network_from_record` reads them back. The weights are
        not among them: they are the ``state_dict``.

        Raises:
            ArmArgumentError: The network holds a model that is not plain data (the exact and
                spatial networks hold their arm: build them again from it instead).
        """
        reason = f"a {self.kind!r} network holds its arm: build it again from the arm instead"
        raise ArmArgumentError(f"network: {reason}", "network", reason)

    def _common_arguments(self) -> dict[str, Any]:
        """The arguments every network has: points, n_joints and task_dim."""
        return {
            "points": [[p.link, p.at] for p in self.points],
            "n_joints": self.n_joints,
            "task_dim": self.task_dim,
        }

    def select(self, indices: Sequence[int]) -> KinematicsNetwork:
        """A network holding only subsystems ``indices`` (in that order)."""
        raise NotImplementedError

    def forward(self, theta: torch.Tensor) -> torch.Tensor:  # pragma: no cover - abstract
        """``(B, m) -> (B, n, l)``."""
        raise NotImplementedError

    def points_and_jacobian(self, theta: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        """The outputs and their input Jacobians, by back-propagation through :meth:`forward`.

        One backward pass: the network runs on n l copies of θ, copy c carrying the unit cotangent
        of output coordinate c, so the gradient of copy c is row c of J_v. Structured networks
        override this with closed forms that agree with it (``tests/test_network_jacobians.py``).

        Args:
            theta: (B, m) joint angles [rad]; it need not (and may) require grad.

        Returns:
            points (B, n, l) and jacobian (B, n, l, m) = ∂points/∂θ, in θ's dtype and device,
            neither requiring grad (also under ``torch.inference_mode``).
        """
        b, m = theta.shape
        k = self.n_points * self.task_dim
        with torch.inference_mode(False), torch.enable_grad():
            copies = theta.detach().clone().repeat(k, 1).requires_grad_(True)  # (k B, m)
            x = self(copies)  # (k B, n, l)
            key = (b, x.dtype, x.device)
            if key not in self._units:  # the unit cotangents, (k B, n, l); one entry kept
                unit = torch.eye(k, dtype=x.dtype, device=x.device).reshape(k, 1, *x.shape[1:])
                self._units = {key: unit.expand(k, b, *x.shape[1:]).flatten(0, 1)}
            (grad,) = torch.autograd.grad(x, copies, self._units[key])
        jac = grad.reshape(k, b, m).transpose(0, 1).reshape(b, *x.shape[1:], m)
        return x[:b].detach(), jac
