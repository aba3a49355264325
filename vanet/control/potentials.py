"""Potential functions Q(θ) > 0 of the control law (32) and the energy (34), chosen by name.

The control law subtracts μ ∂Q/∂θ in every subsystem, so the arm's null-space motion descends Q:

- ``constant``: Q1 = ε1 (46); ∂Q/∂θ = 0, the feedback control of Takegaki and Arimoto.
- ``joint-displacement``: Q2 = ½ |θ(0) − θ|² + ε2 (47): stay near the initial posture.
- ``manipulability``: the paper's Q3 = √det(J Jᵀ) + ε3 (48) is *maximised* "by changing the sign of
  ∂Q/∂θ in (32)". A flipped sign alone breaks the energy argument (39)-(43): with τ^i = δ^i +
  μ ∂Q3/∂θ − ..., Ḣ gains +2 n μ θ̇ᵀ ∂Q3/∂θ, which has no sign. The same torque comes from the
  positive potential Q = w̄ + ε3 − w(θ), w = √det(J Jᵀ), with w̄ >= max w a constant bound: its
  gradient is −∂w/∂θ (exactly the flipped sign), Q >= ε3 > 0, and (39)-(43) hold unchanged. That is
  what ``manipulability`` implements (see ``docs/control.md``).

All three work for planar arms and for spatial URDF chains (:class:`~vanet.arms.chain.ChainArm`):
on a spatial chain the manipulability is that of the end-effector's position Jacobian (3 × m),
with its gradient by autograd (in closed form only on a planar arm's position task). θ(0) may
carry a batch axis, (B, m): one initial posture per run of a batch.

Add a potential by subclassing :class:`Potential` (constructor ``(arm, theta0, epsilon)``) and
registering it in :data:`POTENTIALS`.
"""

from __future__ import annotations

import copy
from typing import Any

import torch

from vanet.arms.planar import PlanarArm
from vanet.arms.virtual import VirtualPoint
from vanet.errors import ArgumentError


def joint_displacement(theta: torch.Tensor, theta0: torch.Tensor) -> torch.Tensor:
    """½ |θ(0) − θ|², the first term of (47) (Fig. 13): ``(B, m), (m,) -> (B,)`` [rad²]."""
    d = theta0.to(theta) - theta
    return 0.5 * (d * d).sum(-1)


def _spatial(arm: Any) -> bool:
    """A spatial chain (its task coordinates start with x, y, z)."""
    return not isinstance(arm, PlanarArm) and not getattr(arm, "planar", True)


def manipulability_rows(arm: Any) -> int:
    """The rows of J in the measure: the planar task's l, or a spatial chain's 3 position rows."""
    return 3 if _spatial(arm) else arm.task_dim


def manipulability(arm: Any, theta: torch.Tensor) -> torch.Tensor:
    """Yoshikawa's measure √det(J Jᵀ) of the actual end-effector, the first term of (48).

    Args:
        arm: The arm; J is its end-effector Jacobian (l × m), of a spatial chain its position
            rows (3 × m).
        theta: (B, m) joint angles [rad].

    Returns:
        (B,) manipulability [m² for l = 2, m³ for a spatial chain].
    """
    j = arm.jacobian(theta, (VirtualPoint(arm.n_joints),))[:, 0, : manipulability_rows(arm)]
    return torch.linalg.det(j @ j.mT).clamp_min(0.0).sqrt()


def manipulability_bound(arm: Any) -> float:
    """A constant w̄ >= √det(J Jᵀ) at every posture.

    det(J Jᵀ) = Π σ_i² <= (|J|_F² / r)^r for r rows (arithmetic-geometric mean), and column j of
    the position rows is a_j × (x − o_j) (planar: the vector from joint j to the end-effector
    turned by 90°), of length <= |x − o_j| <= Σ_{k>=j} l_k; a planar orientation row adds 1 per
    joint.
    """
    rows = manipulability_rows(arm)
    lengths = arm.lengths()
    reach = torch.flip(torch.cumsum(torch.flip(lengths, (0,)), 0), (0,))  # Σ_{k>=j} l_k
    frobenius = float((reach * reach).sum()) + (
        arm.n_joints if rows == 3 and not _spatial(arm) else 0
    )
    return (frobenius / rows) ** (rows / 2)


class Potential:
    """A differentiable potential Q(θ) > 0, minimised through −μ ∂Q/∂θ in (32).

    Args:
        arm: The actual arm.
        theta0: (m,) initial posture θ(0) [rad], or (B, m), one per run of a batch.
        epsilon: The constant ε > 0 of (46)-(48).
    """

    #: ∂Q/∂θ = 0 everywhere (the loop skips the term).
    constant = False

    def __init__(self, arm: Any, theta0: torch.Tensor, epsilon: float):
        self.arm = arm
        self.theta0 = theta0
        self.epsilon = float(epsilon)

    def select(self, rows: torch.Tensor) -> Potential:
        """The potential of the runs ``rows`` (k,) of a batch (θ(0) of those runs)."""
        if self.theta0.ndim < 2:
            return self
        out = copy.copy(self)
        out.theta0 = self.theta0[rows]
        return out

    def value(self, theta: torch.Tensor) -> torch.Tensor:  # pragma: no cover - abstract
        """Q(θ): ``(B, m) -> (B,)``."""
        raise NotImplementedError

    def gradient(self, theta: torch.Tensor) -> torch.Tensor:
        """∂Q/∂θ: ``(B, m) -> (B, m)``; by autograd unless a subclass knows a closed form."""
        with torch.inference_mode(False), torch.enable_grad():  # also from inference mode
            th = theta.clone().requires_grad_(True)
            (grad,) = torch.autograd.grad(self.value(th).sum(), th)
        return grad


class Constant(Potential):
    """Q1 = ε1 (46)."""

    constant = True

    def value(self, theta: torch.Tensor) -> torch.Tensor:
        """ε1 for every posture."""
        return torch.full(theta.shape[:1], self.epsilon, dtype=theta.dtype, device=theta.device)

    def gradient(self, theta: torch.Tensor) -> torch.Tensor:
        """Zero."""
        return torch.zeros_like(theta)


class JointDisplacement(Potential):
    """Q2 = ½ |θ(0) − θ|² + ε2 (47)."""

    def value(self, theta: torch.Tensor) -> torch.Tensor:
        """½ |θ(0) − θ|² + ε2."""
        return joint_displacement(theta, self.theta0) + self.epsilon

    def gradient(self, theta: torch.Tensor) -> torch.Tensor:
        """θ − θ(0)."""
        return theta - self.theta0.to(theta)


class Manipulability(Potential):
    """Q = w̄ + ε3 − √det(J Jᵀ): the manipulability (48) maximised, kept positive (module docstring)."""

    def __init__(self, arm: Any, theta0: torch.Tensor, epsilon: float):
        super().__init__(arm, theta0, epsilon)
        rows = manipulability_rows(arm)
        if arm.n_joints < rows:
            reason = (
                f"manipulability needs at least {rows} joints (det(J Jᵀ) of the {rows} × "
                f"{arm.n_joints} Jacobian is 0 at every posture)"
            )
            raise ArgumentError(reason, "name", reason)
        self.bound = manipulability_bound(arm)
        i, j, k = torch.meshgrid(*(torch.arange(arm.n_joints),) * 3, indexing="ij")
        self._inner = ((i < k) & (k <= j)).double()  # (m, m, m) over (i, j, k)
        self._outer = ((i < j) & (j < k)).double()

    def value(self, theta: torch.Tensor) -> torch.Tensor:
        """w̄ + ε3 − w(θ) >= ε3."""
        return self.bound + self.epsilon - manipulability(self.arm, theta)

    def gradient(self, theta: torch.Tensor) -> torch.Tensor:
        """−∂w/∂θ in closed form for a planar arm's position task (l = 2), else by autograd.

        With d_j = X − P_{j-1} (joint j to the end-effector), Cauchy-Binet gives w² = Σ_{i<j} c_ij²,
        c_ij = d_i × d_j, and ∂d_j/∂θ_k = R d_{max(j,k)} (R: 90-degree turn), so with G_ij = d_i·d_j

        .. math::  ∂w/∂θ_k = (1/w) Σ_{i<j} c_ij ([i<k<=j] (G_ij − G_kj) + [j<k] (G_ki − G_kj)).
        """
        if not isinstance(self.arm, PlanarArm) or self.arm.task_dim != 2:
            return super().gradient(theta)
        joints = self.arm.joint_positions(theta)
        d = joints[:, -1:] - joints[:, :-1]  # (B, m, 2)
        g = d @ d.mT  # (B, m, m)
        c = d[:, :, None, 0] * d[:, None, :, 1] - d[:, :, None, 1] * d[:, None, :, 0]
        inner, outer = self._inner.to(theta), self._outer.to(theta)
        dw = (
            torch.einsum("bij,ijk->bk", c * g, inner)
            + torch.einsum("bij,ijk,bki->bk", c, outer, g)
            - torch.einsum("bij,ijk,bkj->bk", c, inner + outer, g)
        )
        w = (0.5 * (c * c).sum((-2, -1))).sqrt()  # c is antisymmetric: Σ_{i<j} = ½ Σ_{i,j}
        return -dw / w[:, None]


#: Potentials by name, for configs (``potential: {name: manipulability, epsilon: 1.0}``).
POTENTIALS: dict[str, type[Potential]] = {
    "constant": Constant,
    "joint-displacement": JointDisplacement,
    "manipulability": Manipulability,
}
