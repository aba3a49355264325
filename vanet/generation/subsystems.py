"""Holders: one frozen network and the subsystems it serves (their errors (7) and δ^k (12))."""

from __future__ import annotations

from collections.abc import Sequence
from typing import NamedTuple

import torch

from vanet.errors import ConfigError
from vanet.networks.base import KinematicsNetwork
from vanet.planning.base_planner import Planner


class Kinematics(NamedTuple):
    """A holder's network outputs at θ: points (B, n_h, l) [m] and Jacobians (B, n_h, l, m)."""

    points: torch.Tensor
    jacobian: torch.Tensor


class Contribution(NamedTuple):
    """A holder's share of the motion at θ for a plan.

    Attributes:
        sums: (B, 2m + 2 + m²) partial sums [Σ λ^k δ^k, Σ δ^k, Σ E^k, Σ λ^k E^k, Σ λ^k J^kᵀW^kJ^k]
            (the last block only where asked for).
        E: (B, n_h) weighted squared errors (7).
        error: (B, n_h) distance of each point from its target in its weighted coordinates [m]
            (None where not asked for).
    """

    sums: torch.Tensor
    E: torch.Tensor
    error: torch.Tensor | None


class SubsystemGroup:
    """Subsystems served by one frozen network: their points, errors and partial sums.

    Args:
        network: The network holding exactly these subsystems, ``(B, m) -> (B, n_h, l)``; it is
            frozen (``requires_grad=False``, eval mode): weights never change in this mode.
        planners: One planner per subsystem, in the network's output order.
    """

    def __init__(self, network: KinematicsNetwork, planners: Sequence[Planner]):
        if len(planners) != network.n_points:
            raise ConfigError(f"{network.n_points} subsystems but {len(planners)} planners")
        self.network = network.requires_grad_(False).eval()
        self.planners = tuple(planners)

    @property
    def n(self) -> int:
        """Number of subsystems in the group."""
        return len(self.planners)

    @property
    def required(self) -> torch.Tensor:
        """(n_h,) which subsystems must reach their targets for convergence."""
        return torch.tensor([pl.required for pl in self.planners])

    def reset(self, points: torch.Tensor) -> None:
        """Start the planners at the initial points (B, n_h, l)."""
        for k, planner in enumerate(self.planners):
            planner.reset(points[:, k])

    def plan(self, points: torch.Tensor, s: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        """Each planner's target and weights from its own point: two (B, n_h, l) tensors."""
        plans = [pl.plan(points[:, k], s) for k, pl in enumerate(self.planners)]
        return torch.stack([p.target for p in plans], 1), torch.stack([p.weight for p in plans], 1)

    def kinematics(self, theta: torch.Tensor) -> Kinematics:
        """Points X_v^k and Jacobians J_v^k = ∂X_v^k/∂θ at θ (B, m): the network's one call."""
        return Kinematics(*self.network.points_and_jacobian(theta))

    def contribution(
        self,
        kin: Kinematics,
        lam: torch.Tensor,
        targets: torch.Tensor,
        weights: torch.Tensor,
        full: bool = True,
    ) -> Contribution:
        """The group's errors (7), δ^k (12) and partial sums for multipliers ``lam`` (B, n_h).

        Without ``full``, the Gauss-Newton block of ``sums`` and ``error`` are left out (a step's
        proposal needs only the slope and V).
        """
        e = targets - kin.points  # (B, n_h, l)
        we = weights * e  # W^k e^k
        energy = 0.5 * (we * e).sum(-1)  # (B, n_h)
        lam_w = lam[..., None] * weights
        flat = kin.jacobian.flatten(1, 2)  # J_v^k stacked, (B, n_h l, m)
        # One product for Σ λ^k J^kᵀ W^k e^k, Σ J^kᵀ W^k e^k (the sums of δ^k (12)) and the
        # Gauss-Newton matrix Σ λ^k J^kᵀ W^k J^k: Jᵀ [λ W e | W e | λ W J], (B, m, 2 + m).
        columns = [(lam_w * e).flatten(1)[..., None], we.flatten(1)[..., None]]
        if full:
            columns.append(lam_w.flatten(1)[..., None] * flat)
        prod = torch.bmm(flat.transpose(1, 2), torch.cat(columns, -1))
        sums = [
            prod[..., 0],
            prod[..., 1],
            energy.sum(-1, keepdim=True),
            (lam * energy).sum(-1, keepdim=True),
        ]
        if not full:
            return Contribution(torch.cat(sums, -1), energy, None)
        error = torch.linalg.vector_norm(e * (weights > 0), dim=-1)
        return Contribution(torch.cat([*sums, prod[..., 2:].flatten(1)], -1), energy, error)
