"""The exact kinematics as a network (Sec. III-C.2: "to avoid computational error").

The paper builds the generation-mode networks from eqs. (20)/(21) directly, i.e. the Fig. 5(a)
network with its weights set to the link lengths. Here the arm model itself is the network: no
trainable parameters, outputs equal to the arm's forward kinematics.

Its points and Jacobians come in closed form: for a planar arm the Fig. 5 form (one matrix
product of the sinusoidal units, :func:`~vanet.networks.cumulative.sinusoidal_form`, with
C_ik = l_k for the links before point i's and a l_K for its own), for a URDF chain the product of
rotations of :func:`~vanet.networks.spatial.chain_kinematics` with the chain's true link offsets.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any, cast

import torch

from vanet.arms.planar import PlanarArm
from vanet.arms.virtual import KinematicModel, VirtualPoint
from vanet.errors import ArmArgumentError, ArmError
from vanet.networks.base import KinematicsNetwork
from vanet.networks.cumulative import sinusoidal_form, sinusoidal_kinematics
from vanet.networks.spatial import chain_constants, chain_kinematics


class ExactNetwork(KinematicsNetwork):
    """Forward kinematics of ``arm`` at ``points`` as a (frozen) network.

    Args:
        arm: A kinematic model (``PlanarArm`` or ``ChainArm``).
        points: The virtual end-points of the held subsystems.

    Raises:
        ArmArgumentError: Not a kinematic model, or a point beyond its chain.
    """

    kind = "exact"

    def __init__(self, arm: KinematicModel, points: Sequence[VirtualPoint]):
        if not all(hasattr(arm, a) for a in ("n_joints", "task_dim", "points")):
            reason = f"expected a kinematic model (PlanarArm or ChainArm), got {type(arm).__name__}"
            raise ArmArgumentError(f"arm: {reason}", "arm", reason)
        super().__init__(points, arm.n_joints, arm.task_dim)
        self.arm = arm
        self._forms: dict = {}  # closed-form constants per (dtype, device)

    def forward(self, theta: torch.Tensor) -> torch.Tensor:
        """Eqs. (20)/(21) for every held point: ``(B, m) -> (B, n, l)``."""
        return self.arm.points(theta, self.points)

    def select(self, indices: Sequence[int]) -> ExactNetwork:
        """The exact network of a subset of the subsystems."""
        return ExactNetwork(self.arm, [self.points[i] for i in indices])

    def _closed_form(self) -> str | None:
        """Which closed form the arm has: ``planar``, ``chain`` or None (autograd)."""
        if isinstance(self.arm, PlanarArm):
            return "planar"
        planar = getattr(self.arm, "planar", None)
        orientation = getattr(self.arm, "orientation", None)
        if hasattr(self.arm, "structure") and (orientation is False or (planar and orientation)):
            return "chain"  # positions, or a planar chain's link angle
        return None

    def points_and_jacobian(self, theta: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        """The arm's points and their Jacobians J = ∂X/∂θ in closed form, one pass.

        Planar arms and URDF chains (positions, and a planar chain's link angle) use the closed
        forms of the module docstring; any other arm model falls back to autograd.

        Args:
            theta: (B, m) joint angles [rad].

        Returns:
            points (B, n, l) and jacobian (B, n, l, m), in θ's dtype and device, not requiring grad.
        """
        form = self._closed_form()
        if form is None:
            return super().points_and_jacobian(theta)
        if theta.ndim != 2 or theta.shape[-1] != self.n_joints:
            raise ArmError(f"theta must have shape (B, {self.n_joints}), got {tuple(theta.shape)}")
        key = (theta.dtype, theta.device)
        with torch.no_grad():
            if key not in self._forms:
                self._forms[key] = self._constants(form, theta)
            consts = self._forms[key]
            if form == "planar":
                matrix, bias = consts
                return sinusoidal_kinematics(theta.detach(), matrix, bias, self.n_points)
            return self._chain(theta.detach(), *consts)

    def _constants(self, form: str, like: torch.Tensor) -> tuple:
        """The closed form's fixed tensors in ``like``'s dtype and device."""
        link = torch.tensor([p.link - 1 for p in self.points], device=like.device)
        at = torch.tensor([p.at for p in self.points], dtype=like.dtype, device=like.device)
        arm = cast(Any, self.arm)  # a PlanarArm or a ChainArm, as _closed_form found
        if form == "planar":
            lengths = arm.lengths(like)
            j = torch.arange(self.n_joints, device=like.device)
            coef = lengths * (j[None, :] < link[:, None]).to(like)  # (n, m): l_k before link K
            coef[torch.arange(len(link)), link] = at * lengths[link]  # a l_K on link K
            return sinusoidal_form(coef, link if arm.orientation else None)
        s = arm.structure()
        consts = chain_constants(s.axes, s.rotations[:-1], s.offsets[0], self.points, like)
        return (*consts, s.offsets[1:].to(like))

    def _chain(self, theta, basis, axes, base, link, at, offsets):
        """A URDF chain: positions (planar: x, y) and, for a planar chain, the link angle."""
        kin = chain_kinematics(theta, basis, axes, base, offsets, link, at)
        arm = cast(Any, self.arm)
        if not arm.planar:
            return kin.points, kin.jacobian
        x, jac = kin.points[:, :, :2], kin.jacobian[:, :, :2]
        if not arm.orientation:
            return x, jac
        first = kin.frames[link, :, 0]  # (n, 3, B): the link frame's x axis R[:, 0]
        c, s = first[:, 0], first[:, 1]  # (n, B)
        phi = torch.atan2(s, c).T  # φ = atan2(R_10, R_00), as ChainArm.points; (B, n)
        # ∂R[:, 0]/∂θ_j = ω_j × R[:, 0] for the joints j <= k that move the frame.
        turn = torch.linalg.cross(
            kin.omega.expand(len(link), -1, -1, -1),
            first[:, None].expand(-1, self.n_joints, -1, -1),
            dim=2,
        )  # (n, m, 3, B)
        dphi = (c[:, None] * turn[:, :, 1] - s[:, None] * turn[:, :, 0]) / (c * c + s * s)[:, None]
        moves = torch.arange(self.n_joints, device=theta.device)[None, :] <= link[:, None]
        dphi = (dphi * moves[..., None]).permute(2, 0, 1)  # (B, n, m)
        return torch.cat((x, phi[..., None]), -1), torch.cat((jac, dphi[:, :, None]), -2)


__all__ = ["ExactNetwork"]
