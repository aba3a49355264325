"""Points on a URDF chain and their Jacobians from the plant's joint frames (one frame pass a state).

The closed loop of a URDF arm needs the chain's joint frames twice at every state: for the plant's
M and h (:class:`~vanet.dynamics.chain_dynamics.ChainDynamics`) and for the subsystems' virtual end-points
and Jacobians. :class:`ChainPoints` is the subsystems' exact kinematics read off the plant's
frames (:meth:`ChainDynamics.frames`), so that :class:`~vanet.control.Controller` computes them
once per state and hands them to both. With ⁰T_k = (R_k, p_k) body k's pose, ω_j = R_j a_j joint
j's axis and o_k the offset from joint k to the next joint (the chain's end frame after the last)
in body k's frame, a point at fraction a along link k and its geometric Jacobian are

.. math::  X = p_k + a R_k o_k,    ∂X/∂θ_j = ω_j × (X − p_j)  (j <= k),  0  (j > k),

the formulas of :func:`vanet.networks.spatial.chain_kinematics` and
:meth:`vanet.arms.chain.ChainArm.frames_and_jacobian` (``tests/test_chain_points.py`` holds
them against each other). Spatial chains of revolute joints, position coordinates (l = 3).
"""

from __future__ import annotations

from collections.abc import Sequence

import torch

from vanet.arms.virtual import VirtualPoint
from vanet.dynamics.chain_dynamics import ChainDynamics, ChainFrames, constants_like
from vanet.errors import ArmError


class ChainPoints:
    """The virtual end-points (B, n, 3) and Jacobians (B, n, 3, m) of a chain, from its plant's frames.

    A :class:`~vanet.control.law.VirtualKinematics` (``θ -> (X_v, J_v)``) whose :meth:`at` takes
    the frames instead, when the caller has them.

    Args:
        plant: The chain's dynamics; its ``arm`` (a spatial :class:`~vanet.arms.chain.ChainArm`
            with position coordinates) gives the link offsets o_k.
        points: The n virtual end-points.

    Raises:
        ArmError: The plant has no spatial position arm, a prismatic joint, a point beyond the
            chain, or its arm's points are not those of the plant's frames.
    """

    def __init__(self, plant: ChainDynamics, points: Sequence[VirtualPoint]):
        arm, m = plant.arm, plant.n_joints
        if arm is None or not hasattr(arm, "structure") or arm.planar or arm.orientation:
            raise ArmError(f"ChainPoints needs a spatial ChainArm with positions, got {arm!r}")
        if "prismatic" in plant.model.kinds:
            raise ArmError(f"ChainPoints: {plant.model.name!r} has a prismatic joint")
        for p in points:
            if p.link > m:
                raise ArmError(f"point on link {p.link} is outside the {m}-link chain")
        self.plant, self.points = plant, tuple(points)
        link = torch.tensor([p.link - 1 for p in self.points])  # (n,), 0-based
        at = torch.tensor([p.at for p in self.points], dtype=torch.float64)
        reach = at[:, None] * arm.structure().offsets[1:][link]  # a o_k in body k's frame, (n, 3)
        self._f64 = {
            "local": torch.cat((reach, torch.ones(len(link), 1, dtype=torch.float64)), -1),
            "moves": (torch.arange(m)[None] <= link[:, None])[..., None, None],  # (n, m, 1, 1)
            "link": link,
        }
        self._cache: dict[tuple[torch.dtype, torch.device], dict[str, torch.Tensor]] = {}
        self._check(arm)

    def _check(self, arm) -> None:
        """Refuse an arm whose points the plant's frames do not reproduce (:meth:`ChainArm.frames_and_jacobian`)."""
        theta = torch.linspace(0.3, 1.1, self.plant.n_joints, dtype=torch.float64)[None]
        pos, _, geo = arm.frames_and_jacobian(theta, self.points)
        x, jac = self(theta)
        err = max(float((x - pos).abs().max()), float((jac - geo[:, :, :3]).abs().max()))
        # the same chain by two float64 formulas agrees to ~1e-15 m; a different body layout (a
        # wrong offset or axis) is off by millimetres: 1e-9 m tells the two apart
        if not err < 1e-9:
            raise ArmError(f"ChainPoints: the arm {arm.name!r} and the plant's bodies disagree")

    def _constants(self, like: torch.Tensor) -> dict[str, torch.Tensor]:
        return constants_like(self._cache, self._f64, like)

    def __call__(self, theta: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        """The points and Jacobians at θ: ``(B, m) -> (B, n, 3), (B, n, 3, m)`` [m, m/rad]."""
        return self.at(self.plant.frames(theta))

    def at(self, frames: ChainFrames) -> tuple[torch.Tensor, torch.Tensor]:
        """The points and Jacobians from the plant's frames (module docstring): as :meth:`__call__`."""
        c = self._constants(frames.poses)
        poses = frames.poses  # (m, B, 4, 4)
        x = (poses[c["link"]] @ c["local"][:, None, :, None])[..., :3, 0]  # (n, B, 3)
        lever = x[:, None] - poses[:, :, :3, 3]  # X − p_j, (n, m, B, 3)
        cols = torch.linalg.cross(frames.axes[None, ..., :3], lever) * c["moves"]  # ω_j × (X − p_j)
        return x.transpose(0, 1), cols.permute(2, 0, 3, 1)

    def __repr__(self) -> str:
        return f"ChainPoints({self.plant.model.name!r}, points={len(self.points)})"


__all__ = ["ChainPoints"]
