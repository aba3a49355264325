"""Analytic planar n-link arm: forward kinematics of any chain point, eqs. (20)-(23), and Jacobians."""

from __future__ import annotations

from collections.abc import Sequence

import torch

from vanet.arms.link import Link
from vanet.arms.virtual import VirtualPoint
from vanet.errors import ArmArgumentError, ArmError


class PlanarArm:
    """A planar serial arm with revolute joints and relative joint angles.

    θ_1 is measured from the x-axis, θ_j (j > 1) from link j-1. With φ_k = Σ_{j<=k} θ_j, the joint
    positions are P_k = Σ_{j<=k} l_j (cos φ_j, sin φ_j) (eqs. (20)/(21), recursively (22)/(23)), and
    the point at fraction a along link k is P_{k-1} + a l_k (cos φ_k, sin φ_k).

    Args:
        links: The links from the base outwards.
        orientation: If True, task coordinates are (x, y, φ) with φ the absolute angle of the point's
            link (l = 3, as in Fig. 2); otherwise (x, y) (l = 2).
        name: A name for messages and files.

    Raises:
        ArmArgumentError: No links, or an argument of the wrong kind (the error names it).
    """

    def __init__(self, links: Sequence[Link], orientation: bool = False, name: str = "planar"):
        if len(links) == 0:
            raise ArmArgumentError("an arm needs at least one link", "links", "needs at least one")
        for k, lk in enumerate(links):
            if not isinstance(lk, Link):
                reason = f"[{k}] is not a Link, got {lk!r}"
                raise ArmArgumentError(f"links: {reason}", "links", reason)
        if not isinstance(orientation, bool):
            reason = f"must be True or False, got {orientation!r}"
            raise ArmArgumentError(f"orientation: {reason}", "orientation", reason)
        self.links = tuple(links)
        self.orientation = orientation
        self.name = name
        self._lengths = torch.tensor([lk.length for lk in self.links], dtype=torch.float64)
        self._limits = torch.tensor([lk.limits for lk in self.links], dtype=torch.float64)

    @classmethod
    def uniform(cls, n: int, length: float, **kwargs) -> PlanarArm:
        """An n-link arm with equal links of ``length`` [m] (mass 1 kg, uniform rods)."""
        return cls([Link(length=length) for _ in range(n)], **kwargs)

    @property
    def n_joints(self) -> int:
        """m, the number of joints (= links)."""
        return len(self.links)

    #: Degrees of freedom of a rigid frame in the plane (x, y, angle).
    frame_dim = 3

    @property
    def task_dim(self) -> int:
        """l, the dimension of a point's task coordinates."""
        return 3 if self.orientation else 2

    def lengths(self, like: torch.Tensor | None = None) -> torch.Tensor:
        """Link lengths [m], (m,), in ``like``'s dtype and device."""
        return self._lengths if like is None else self._lengths.to(like)

    def limits(self, like: torch.Tensor | None = None) -> torch.Tensor:
        """Joint limits [rad], (m, 2) with columns (θ_min, θ_max)."""
        return self._limits if like is None else self._limits.to(like)

    def _check(self, theta: torch.Tensor) -> None:
        if theta.ndim != 2 or theta.shape[-1] != self.n_joints:
            raise ArmError(f"theta must have shape (B, {self.n_joints}), got {tuple(theta.shape)}")

    def _index(self, points: Sequence[VirtualPoint], like: torch.Tensor):
        for p in points:
            if p.link > self.n_joints:
                raise ArmError(f"point on link {p.link} is outside the {self.n_joints}-link chain")
        link = torch.tensor([p.link - 1 for p in points], device=like.device)
        at = torch.tensor([p.at for p in points], dtype=like.dtype, device=like.device)
        return link, at

    def joint_positions(self, theta: torch.Tensor) -> torch.Tensor:
        """Base, every joint and the end-effector: ``(B, m) -> (B, m + 1, 2)`` [m]."""
        self._check(theta)
        phi = torch.cumsum(theta, dim=-1)  # (B, m)
        seg = self.lengths(theta) * torch.stack((phi.cos(), phi.sin()), dim=-1).movedim(-1, 0)
        tips = torch.cumsum(seg.movedim(0, -1), dim=-2)  # (B, m, 2)
        base = torch.zeros_like(tips[:, :1])
        return torch.cat((base, tips), dim=-2)

    def _positions(self, theta: torch.Tensor, link: torch.Tensor, at: torch.Tensor):
        """Joint positions (B, m + 1, 2), the points' positions (B, n, 2) and link angles (B, n)."""
        phi = torch.cumsum(theta, dim=-1)  # (B, m)
        joints = self.joint_positions(theta)  # (B, m + 1, 2)
        phi_k = phi[:, link]  # (B, n)
        reach = at * self.lengths(theta)[link]  # (n,)
        xy = joints[:, link] + reach[:, None] * torch.stack((phi_k.cos(), phi_k.sin()), dim=-1)
        return joints, xy, phi_k

    def _coordinates(self, xy: torch.Tensor, phi_k: torch.Tensor) -> torch.Tensor:
        return torch.cat((xy, phi_k[..., None]), dim=-1) if self.orientation else xy

    def _jacobian(self, joints: torch.Tensor, xy: torch.Tensor, link: torch.Tensor) -> torch.Tensor:
        diff = xy[:, :, None, :] - joints[:, None, :-1, :]  # (B, n, m, 2): joint j sits at P_{j-1}
        j_idx = torch.arange(self.n_joints, device=xy.device)
        mask = (j_idx[None, :] <= link[:, None]).to(xy.dtype)  # (n, m)
        jx = -diff[..., 1] * mask
        jy = diff[..., 0] * mask
        rows = [jx, jy]
        if self.orientation:
            rows.append(mask.expand_as(jx))
        return torch.stack(rows, dim=-2)  # (B, n, l, m)

    def points(self, theta: torch.Tensor, points: Sequence[VirtualPoint]) -> torch.Tensor:
        """Task coordinates of the given chain points: ``(B, m) -> (B, n, l)``.

        Positions in [m]; with ``orientation`` a third coordinate, the link's angle φ_k [rad].
        """
        link, at = self._index(points, theta)
        _, xy, phi_k = self._positions(theta, link, at)
        return self._coordinates(xy, phi_k)

    def jacobian(self, theta: torch.Tensor, points: Sequence[VirtualPoint]) -> torch.Tensor:
        """Analytic Jacobians dX^k/dθ of the given points: ``(B, m) -> (B, n, l, m)``.

        Column j of a point on link k is the 90-degree rotation of (X - P_{j-1}) for j <= k and zero
        beyond; the orientation row is 1 for j <= k.
        """
        return self.points_and_jacobian(theta, points)[1]

    def points_and_jacobian(
        self, theta: torch.Tensor, points: Sequence[VirtualPoint]
    ) -> tuple[torch.Tensor, torch.Tensor]:
        """:meth:`points` and :meth:`jacobian` at once, from one pass over the joint positions."""
        link, at = self._index(points, theta)
        joints, xy, phi_k = self._positions(theta, link, at)
        return self._coordinates(xy, phi_k), self._jacobian(joints, xy, link)

    def __repr__(self) -> str:
        lengths = ", ".join(f"{lk.length:g}" for lk in self.links)
        return f"PlanarArm(name={self.name!r}, lengths=[{lengths}], l={self.task_dim})"
