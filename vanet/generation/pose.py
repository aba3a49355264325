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

:class:`PoseGroup` is the generator's holder of pose subsystems: it hands the flow e and J̃ in place
of X* − X and J_v, so every sum of the flow (Σ λ δ, Σ E, the Gauss-Newton matrix) and V (9) are
those of the pose error, with a target orientation per batch element (the planners' φ*).
"""

from __future__ import annotations

from collections.abc import Sequence

import torch

from vanet.arms import rotations
from vanet.arms.virtual import VirtualPoint
from vanet.errors import ArmError
from vanet.generation.subsystems import Kinematics, SubsystemGroup
from vanet.networks.exact import ExactNetwork
from vanet.planning.base_planner import Planner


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
    points: torch.Tensor,
    targets: torch.Tensor,
    jacobian: torch.Tensor,
    target_rotation: torch.Tensor | None = None,
) -> tuple[torch.Tensor, torch.Tensor]:
    """The error (7) of pose subsystems and the Jacobian J̃ = −∂e/∂θ that takes J_v's place in (12).

    Args:
        points: (B, n, 6) pose coordinates X = (p, φ) [m, rad].
        targets: (B, n, 6) targets X* = (p*, φ*).
        jacobian: (B, n, 6, m) ∂X/∂θ.
        target_rotation: Optionally R* = exp φ* (B, n, 3, 3); otherwise computed from φ*.

    Returns:
        e (B, n, 6) (:func:`pose_error`) and J̃ (B, n, 6, m) = (J_p, J_l(e_R)^{-1} J_r(φ) ∂φ/∂θ),
        so that δ = J̃ᵀ W e = −∂E/∂θ with E = ½ eᵀ W e.
    """
    p, phi = _split(points)
    p_t, phi_t = _split(targets)
    rot, jr = rotations.exp_and_right_jacobian(phi)
    body = jr @ jacobian[..., 3:, :]  # Rᵀ J_ω
    goal = rotations.exp(phi_t) if target_rotation is None else target_rotation
    e_r = rotations.log(rot.mT @ goal)
    turn = rotations.left_jacobian_inverse(e_r) @ body
    return torch.cat((p_t - p, e_r), -1), torch.cat((jacobian[..., :3, :], turn), -2)


def pose_distance(points: torch.Tensor, targets: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
    """Distance [m] and angle [rad] between poses (..., 6): two (...) tensors."""
    e = pose_error(points, targets)
    return e[..., :3].norm(dim=-1), e[..., 3:].norm(dim=-1)


class PoseGroup(SubsystemGroup):
    """Subsystems on pose coordinates: the generation flow sees the pose error and J̃.

    The points are pose coordinates (p, φ = log R) of a spatial
    :class:`~vanet.arms.chain.ChainArm` with ``orientation`` (exact kinematics, closed form); for
    each subsystem the flow's error is e = :func:`pose_error` (X, X*) and its Jacobian J̃
    (:func:`pose_residual`) instead of X* − X and J_v, so that δ^k = J̃ᵀ W e = −∂E^k/∂θ (12) and
    V (9) is the pose error's. A point whose orientation weights are zero is a position subsystem
    (its e and J̃ are then p* − p and J_p).

    Args:
        arm: A spatial ChainArm with pose coordinates (l = 6).
        points: The held subsystems' virtual end-points.
        planners: One planner per point (targets in pose coordinates).
    """

    def __init__(self, arm, points: Sequence[VirtualPoint], planners: Sequence[Planner]):
        if getattr(arm, "planar", True) or getattr(arm, "task_dim", 0) != 6:
            raise ArmError("a PoseGroup needs a spatial ChainArm with pose coordinates (l = 6)")
        super().__init__(ExactNetwork(arm, points), planners)
        self.arm = arm
        self.points = tuple(points)
        self._goal: tuple[torch.Tensor, torch.Tensor] | None = None
        self._fresh: torch.Tensor | None = None  # the points of the last kinematics
        self._recent: tuple[tuple[tuple[torch.Tensor, ...], Answer], ...] = ()

    def kinematics(self, theta: torch.Tensor) -> Kinematics:
        """Pose coordinates (B, n_h, 6) and ∂X/∂θ (B, n_h, 6, m) in closed form, one pass."""
        pos, rot, geo = self.arm.frames_and_jacobian(theta.detach(), self.points)
        phi = rotations.log(rot)
        turn = rotations.right_jacobian_inverse(phi) @ (rot.mT @ geo[:, :, 3:])  # ∂φ/∂θ
        points = torch.cat((pos, phi), -1)
        self._fresh = points
        return Kinematics(points, torch.cat((geo[:, :, :3], turn), -2))

    def residual(self, kin: Kinematics, targets: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        """:func:`pose_residual` (e, J̃) at ``kin`` for ``targets`` (B, n_h, 6), computed once.

        A step of the flow evaluates the residual twice at the same state: at a proposal
        (:meth:`contribution` without ``full``), and once the step is decided, at the accepted
        elements' proposal and the others' previous state with the next plan (the same targets for
        a fixed goal). The last two answers are kept, and every element whose points, Jacobian and
        targets equal one of theirs exactly takes that answer (the same arithmetic on the same
        numbers); the points of the last :meth:`kinematics` are a new state and not looked up;
        otherwise (a new state, a compacted batch, a moving target) it is computed,
        with R* = exp φ* kept while the target orientations stay the same.
        """
        inputs = (kin.points, kin.jacobian, targets)
        fresh = self._fresh is not None and self._fresh is kin.points  # a new state: no recall
        found = None if fresh else _recall(self._recent, inputs)
        if found is not None:
            answer = found
        else:
            phi_t = targets[..., 3:]
            if self._goal is None or not torch.equal(self._goal[0], phi_t):
                self._goal = (phi_t.clone(), rotations.exp(phi_t))
            answer = pose_residual(kin.points, targets, kin.jacobian, self._goal[1])
        kept = tuple(x.clone() for x in inputs)  # copies: a caller's later in-place change
        self._recent = (*self._recent[-1:], (kept, answer))  # cannot make a stale match
        return answer

    def contribution(self, kin: Kinematics, lam, targets, weights, *args, **kwargs):
        """The flow's sums with e = pose error and J̃ = −∂e/∂θ (as targets − (targets − e))."""
        e, jt = self.residual(kin, targets)
        return super().contribution(
            Kinematics(targets - e, jt), lam, targets, weights, *args, **kwargs
        )


Answer = tuple[torch.Tensor, torch.Tensor]


def _recall(
    recent: tuple[tuple[tuple[torch.Tensor, ...], Answer], ...], inputs: tuple[torch.Tensor, ...]
) -> Answer | None:
    """The answer for ``inputs`` assembled per batch element from ``recent`` ones, or None.

    An element takes the (e, J̃) rows of the first recent answer whose inputs (points, Jacobian,
    targets) equal its own exactly; None when some element has no such answer.
    """
    picks, covered = [], None
    for old, answer in recent:
        if any(a.shape != b.shape or a.dtype != b.dtype for a, b in zip(old, inputs)):
            continue
        same = None
        for a, b in zip(old, inputs):
            eq = (a == b).flatten(1).all(1)
            same = eq if same is None else same & eq
        assert same is not None
        if covered is not None:
            same = same & ~covered
        picks.append((same, answer))
        covered = same if covered is None else covered | same
    if covered is None or not bool(covered.all()):
        return None
    e, jt = picks[-1][1]
    for same, (e_k, jt_k) in reversed(picks[:-1]):
        if bool(same.all()):
            e, jt = e_k, jt_k
        elif bool(same.any()):
            e = torch.where(same[:, None, None], e_k, e)
            jt = torch.where(same[:, None, None, None], jt_k, jt)
    return e, jt
