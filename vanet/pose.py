r"""Pose task coordinates for spatial chains: the orientation error, its Jacobian, δ and E (l = 6).

A pose subsystem controls a point's position p and its frame's orientation R. Its task coordinates
are X = (p, φ) with φ = log R (:class:`~vanet.arms.chain.ChainArm` with ``orientation``), and its
target X* = (p*, φ*) with φ* = log R*. Rotation vectors cannot be subtracted (φ* − φ is not the
rotation from R to R*, and it jumps where |φ| passes π), so the error (7) is the pose error

.. math::
    e = \begin{pmatrix} p^* - p \\ \log(R^T R^*) \end{pmatrix}, \qquad
    E = ½ e^T W e, \qquad δ = -∂E/∂θ = \tilde J^T W e,

with the orientation part the rotation vector of the rotation that takes R to R* (the negative
of the rotation vector of R*ᵀR), in the axes of the point's frame, which at the goal are those of
the target frame: a weight per axis of the tool (W = diag(w_x, w_y, w_z [N/m], w_rx, w_ry, w_rz
[N·m/rad])); w_rz = 0 leaves a symmetric tool free to turn about its z axis. The Jacobian that plays
J_v's role in (12) and in the Gauss-Newton matrix is J̃ = -∂e/∂θ:

.. math::
    \tilde J = \begin{pmatrix} J_p \\ J_l^{-1}(e_R) R^T J_ω \end{pmatrix}, \qquad
    R^T J_ω = J_r(φ) \frac{∂φ}{∂θ},

from R*ᵀR(θ + dθ) = R*ᵀR exp[Rᵀ J_ω dθ]× and exp(ρ + dρ) = exp(ρ) exp(J_r(ρ) dρ) with
ρ = log(R*ᵀR) = −e_R, J_r(−e) = J_l(e). Only X and ∂X/∂θ are needed, so any network that outputs
pose coordinates (and its Jacobian) serves: :func:`pose_residual` turns them into (e, J̃), where the
generation flow of a position subsystem uses e = X* − X and J̃ = J_v.

:class:`PoseNetwork` makes today's generator (which subtracts, e = X* − X) compute exactly this
error: its coordinates are taken relative to a fixed reference rotation per point, ρ = log(R_refᵀ
R), so with R_ref = R* and the target ρ* = 0 the subtraction gives e_R = −ρ = log(RᵀR*). The
reference is shared by the whole batch (the generator evaluates the network on subsets and copies
of its batch); per-element orientation goals need :func:`pose_residual` in the flow.
"""

from __future__ import annotations

from collections.abc import Sequence

import torch

from vanet import rotations
from vanet.errors import ArmError
from vanet.networks.base import KinematicsNetwork
from vanet.planning import Plan, Planner
from vanet.virtual import VirtualPoint


def _split(x: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
    if x.shape[-1] != 6:
        raise ArmError(f"pose coordinates need 6 values (x, y, z, φx, φy, φz), got {x.shape[-1]}")
    return x[..., :3], x[..., 3:]


def pose_error(points: torch.Tensor, targets: torch.Tensor) -> torch.Tensor:
    """The pose error e = (p* − p, log(Rᵀ R*)) of pose coordinates: (..., 6), (..., 6) -> (..., 6).

    Args:
        points: (..., 6) current pose coordinates X = (p [m], φ = log R [rad]).
        targets: (..., 6) target pose coordinates X* = (p*, φ*), broadcastable to ``points``.

    Returns:
        (..., 6): position error [m] in the base frame, orientation error [rad] in the point's
        frame (|e_R| <= π, the angle between R and R*).
    """
    p, phi = _split(points)
    p_t, phi_t = _split(targets)
    rel = rotations.exp(phi).mT @ rotations.exp(phi_t)
    return torch.cat((p_t - p, rotations.log(rel)), -1)


def pose_residual(
    points: torch.Tensor, targets: torch.Tensor, jacobian: torch.Tensor
) -> tuple[torch.Tensor, torch.Tensor]:
    """The error (7) of pose subsystems and the Jacobian J̃ = −∂e/∂θ that takes J_v's place in (12).

    Args:
        points: (B, n, 6) pose coordinates X = (p, φ) [m, rad].
        targets: (B, n, 6) targets X* = (p*, φ*).
        jacobian: (B, n, 6, m) ∂X/∂θ.

    Returns:
        e (B, n, 6) (:func:`pose_error`) and J̃ (B, n, 6, m) = (J_p, J_l(e_R)^{-1} J_r(φ) ∂φ/∂θ),
        so that δ = J̃ᵀ W e = −∂E/∂θ with E = ½ eᵀ W e.
    """
    e = pose_error(points, targets)
    phi = points[..., 3:]
    body = rotations.right_jacobian(phi) @ jacobian[..., 3:, :]  # Rᵀ J_ω
    turn = rotations.left_jacobian_inverse(e[..., 3:]) @ body
    return e, torch.cat((jacobian[..., :3, :], turn), -2)


def pose_distance(points: torch.Tensor, targets: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
    """Distance [m] and angle [rad] between poses (..., 6): two (...) tensors."""
    e = pose_error(points, targets)
    return e[..., :3].norm(dim=-1), e[..., 3:].norm(dim=-1)


class PoseNetwork(KinematicsNetwork):
    """Exact pose coordinates of a spatial chain, relative to a fixed reference rotation per point.

    Output k is (p_k, log(R_refᵏᵀ R_k)): the point's position and the rotation vector of its frame
    relative to the reference (the base frame where none is given). With the reference at a
    point's target orientation, the generator's e = X* − X with X* = (p*, 0) is the pose error of
    :func:`pose_error` (module docstring), and its Jacobian is ∂X/∂θ = (J_p, J_r(ρ)^{-1} Rᵀ J_ω).

    Args:
        arm: A spatial :class:`~vanet.arms.chain.ChainArm`.
        points: The virtual end-points of the held subsystems.
        references: One (3, 3) rotation (or None: the base frame) per point; the whole batch shares
            them.
    """

    kind = "pose"
    references: torch.Tensor  # (n, 3, 3), a buffer

    def __init__(self, arm, points: Sequence[VirtualPoint], references=None):
        if getattr(arm, "planar", True) or not hasattr(arm, "frames"):
            raise ArmError("a PoseNetwork needs a spatial ChainArm (URDF backend, 3-D chain)")
        super().__init__(points, arm.n_joints, 6)
        self.arm = arm
        refs = [None] * len(self.points) if references is None else list(references)
        if len(refs) != len(self.points):
            raise ArmError(f"references: expected {len(self.points)} rotations, got {len(refs)}")
        eye = torch.eye(3, dtype=torch.float64)
        mats = [eye if r is None else torch.as_tensor(r, dtype=torch.float64) for r in refs]
        for k, r in enumerate(mats):
            ortho = (r.mT @ r - eye).abs().max()
            if r.shape != (3, 3) or not ortho < 1e-9 or not torch.linalg.det(r) > 0:
                raise ArmError(f"references[{k}]: not a rotation matrix (RᵀR = I, det R = 1)")
        self.register_buffer("references", torch.stack(mats))  # (n, 3, 3)

    def forward(self, theta: torch.Tensor) -> torch.Tensor:
        """``(B, m) -> (B, n, 6)``: position [m] and log(R_refᵀ R) [rad] of every held point."""
        pos, rot = self.arm.frames(theta, self.points)
        rel = self.references.to(rot).mT @ rot
        return torch.cat((pos, rotations.log(rel)), -1)

    def points_and_jacobian(self, theta: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        """Points (B, n, 6) and Jacobians (B, n, 6, m) in closed form (no autograd)."""
        theta = theta.detach()
        pos, rot = self.arm.frames(theta, self.points)
        rho = rotations.log(self.references.to(rot).mT @ rot)
        geo = self.arm.geometric_jacobian(theta, self.points)
        turn = rotations.right_jacobian_inverse(rho) @ (rot.mT @ geo[:, :, 3:])
        return torch.cat((pos, rho), -1), torch.cat((geo[:, :, :3], turn), -2)

    def select(self, indices: Sequence[int]) -> PoseNetwork:
        """The pose network of a subset of the subsystems (with their references)."""
        return PoseNetwork(self.arm, [self.points[i] for i in indices], self.references[indices])


class PosePlanner(Planner):
    """A fixed pose goal: target X* = (p*, φ*) with separate weights for position and orientation.

    Args:
        goal: (6,) or (B, 6) target pose coordinates (p* [m], φ* [rad]) in the network's
            coordinates (φ* = 0 for a :class:`PoseNetwork` whose reference is the target).
        weight: (w_p, w_R) [N/m, N·m/rad], or 6 values (w_x, w_y, w_z, w_rx, w_ry, w_rz).
        schedule: ``inverse-distance`` (Fig. 8: the position weights divided by the distance
            |p* − p|, the orientation weights by the angle between R and R*, each floored at
            ``min_distance``) or ``constant``.
        min_distance: Floor [m, rad] of the inverse-distance schedule.
        required: Whether the point must reach its target for convergence (default yes).
    """

    def __init__(
        self,
        goal,
        weight: Sequence[float] = (1.0, 1.0),
        schedule: str = "inverse-distance",
        min_distance: float = 1e-5,
        required: bool | None = None,
    ):
        w = tuple(float(v) for v in weight)
        if len(w) == 2:
            w = (w[0],) * 3 + (w[1],) * 3
        if len(w) != 6 or any(not v >= 0 for v in w) or not any(v > 0 for v in w):
            raise ArmError(f"weight: expected 2 or 6 values >= 0, not all zero, got {weight!r}")
        if schedule not in ("constant", "inverse-distance"):
            raise ArmError(f"schedule: must be constant or inverse-distance, got {schedule!r}")
        super().__init__(w, schedule, min_distance, required)
        self.goal = goal

    def target(self, x: torch.Tensor, s: torch.Tensor) -> torch.Tensor:
        """X*, broadcast to (B, 6)."""
        return torch.as_tensor(self.goal, dtype=x.dtype, device=x.device).expand_as(x)

    def plan(self, x: torch.Tensor, s: torch.Tensor) -> Plan:
        """X* and the diagonal of W (B, 6) for the current pose coordinates ``x`` (B, 6)."""
        target = self.target(x, s)
        w = torch.as_tensor(self.weight, dtype=x.dtype, device=x.device).expand_as(x)
        if self.schedule == "inverse-distance":
            dist, ang = pose_distance(x, target)
            scale = torch.stack((dist, ang), -1).clamp_min(self.min_distance)  # (B, 2)
            w = w / scale.repeat_interleave(3, -1)
        return Plan(target, w)
