"""The plant and the subsystems' points for a control kernel: planar arms, the joint stops.

Written from a :class:`~vanet.kernels.control_structure.ControlStructure` whose constants are Python
floats, with element-wise operations and reductions only (products with the structure's constant
matrices as broadcast sums, no matrix-product, cumulative-sum or LAPACK calls), so that inductor
fuses the whole step into loops. The formulas are those of the eager reference, term for term:

- a planar arm (:class:`~vanet.dynamics.planar_dynamics.PlanarDynamics`): φ = T θ,
  M = Tᵀ (A ∘ cos(φ_i − φ_j)) T, h = Tᵀ h_φ with h_φ,i = Σ_j A_ij sin(φ_i − φ_j) φ̇_j²,
  A = Rᵀ diag(m) R + diag(I); the points X = P_{k−1} + a l_k (cos φ_k, sin φ_k) (20)-(23) and
  their Jacobians (columns j <= k: the 90-degree turn of X − P_{j−1}, and 1 for the link angle),
  as :meth:`vanet.arms.planar.PlanarArm.points_and_jacobian`;
- a URDF chain: :mod:`vanet.kernels.control_chain`;
- the joint stops (:class:`~vanet.dynamics.planar_dynamics.JointStops`).

Every batched quantity has the batch on its last axis (θ (m, B), M (m, m, B), ...), and a
constant a batch axis of one (:func:`constant`): the innermost loop of every fused operation is
then the loop over the batch, contiguous in memory, which inductor vectorizes (with the batch
first, the innermost loops would run over the joints, 2 to 7 long, one element at a time).
"""

from __future__ import annotations

from typing import NamedTuple

import torch

from vanet.kernels.control_structure import ControlStructure


class Kinematics(NamedTuple):
    """The points and their Jacobians at one θ, and what the plant shares with them (batch last).

    Attributes:
        points: (n, l, B) X_v^i.
        jacobian: (n, l, m, B) ∂X_v^i/∂θ.
        frames: The plant's frames at θ (planar: φ (m, B) and the joints (m + 1, 2, B); chain:
            :class:`vanet.kernels.control_chain.Frames`).
    """

    points: torch.Tensor
    jacobian: torch.Tensor
    frames: tuple


def constant(values, like: torch.Tensor) -> torch.Tensor:
    """A constant of the structure (nested Python numbers) in ``like``'s dtype and device.

    Its shape is that of ``values`` and a batch axis of one last, so that it broadcasts against
    the batch: ``[[1, 2], [3, 4]]`` is (2, 2, 1).
    """
    return torch.tensor(values, dtype=like.dtype, device=like.device)[..., None]


def identity(n: int, like: torch.Tensor) -> torch.Tensor:
    """The n × n identity as a constant (:func:`constant`): (n, n, 1)."""
    return constant([[float(i == j) for j in range(n)] for i in range(n)], like)


def times(a: torch.Tensor, b: torch.Tensor) -> torch.Tensor:
    """A B over the two axes before the batch, as a broadcast sum (no matrix-product call).

    ``a`` (..., r, s, B), ``b`` (..., s, c, B) -> (..., r, c, B); either may be a constant.
    """
    return (a[..., :, :, None, :] * b[..., None, :, :, :]).sum(-3)


def transpose(a: torch.Tensor) -> torch.Tensor:
    """Aᵀ over the two axes before the batch: (..., r, s, B) -> (..., s, r, B)."""
    return a.transpose(-3, -2)


def _lower(m: int) -> list[list[float]]:
    """T, the lower-triangular ones: φ = T θ."""
    return [[1.0 if j <= i else 0.0 for j in range(m)] for i in range(m)]


def planar_kinematics(s: ControlStructure, theta: torch.Tensor) -> Kinematics:
    """The subsystems' points and Jacobians on a planar arm ((20)-(23)) at θ (m, B); frames: φ, the joints."""
    m = s.m
    tri = constant(_lower(m), theta)  # (m, m, 1)
    phi = (tri * theta[None]).sum(1)  # (m, B)
    turn = torch.stack((phi.cos(), phi.sin()), 1)  # (m, 2, B)
    seg = constant(s.lengths, theta)[:, None] * turn
    tips = (tri[:, :, None] * seg[None]).sum(1)  # P_1 .. P_m, (m, 2, B)
    joints = torch.cat((torch.zeros_like(tips[:1]), tips), 0)  # P_0 .. P_m
    link = [int(p[0]) - 1 for p in s.points]
    reach = constant([p[1] * s.lengths[k] for p, k in zip(s.points, link)], theta)  # a l_k, (n, 1)
    index = torch.tensor(link, device=theta.device)
    x = joints[index] + reach[:, None] * turn[index]  # (n, 2, B)
    diff = x[:, None] - joints[None, :-1]  # X − P_{j−1}, (n, m, 2, B)
    moves = constant([[1.0 if j <= k else 0.0 for j in range(m)] for k in link], theta)  # (n, m, 1)
    rows = [-diff[:, :, 1] * moves, diff[:, :, 0] * moves]  # (n, m, B) each
    if s.orientation:
        x = torch.cat((x, phi[index][:, None]), 1)
        rows.append(moves.expand_as(rows[0]))
    return Kinematics(x, torch.stack(rows, 1), (phi, joints))


def _planar_constants(s: ControlStructure) -> list[list[float]]:
    """A = Rᵀ diag(m) R + diag(I), R_ki the lever of link i's angle on link k's centre of mass."""
    m = s.m
    length, mass, com, inertia = ([lk[i] for lk in s.links] for i in range(4))

    def lever(k: int, i: int) -> float:
        return length[i] if k > i else (com[k] if k == i else 0.0)

    return [
        [
            sum(lever(k, i) * mass[k] * lever(k, j) for k in range(m))
            + (inertia[i] if i == j else 0.0)
            for j in range(m)
        ]
        for i in range(m)
    ]


def planar_plant(
    s: ControlStructure, frames: tuple, dtheta: torch.Tensor
) -> tuple[torch.Tensor, torch.Tensor]:
    """M (m, m, B) and h (m, B) of a planar arm at its frames (φ, ...) and θ̇ (m, B)."""
    phi = frames[0]
    a = constant(_planar_constants(s), phi)
    tri = constant(_lower(s.m), phi)
    diff = phi[:, None] - phi[None]  # φ_i − φ_j, (m, m, B)
    mass = times(transpose(tri), times(a * diff.cos(), tri))  # Tᵀ (A ∘ cos) T
    rate = (tri * dtheta[None]).sum(1)  # φ̇ = T θ̇
    h_phi = (a * diff.sin() * (rate * rate)[None]).sum(1)
    return mass, (h_phi[:, None] * tri).sum(0)  # Tᵀ h_φ


def stops(
    s: ControlStructure, theta: torch.Tensor, dtheta: torch.Tensor
) -> tuple[torch.Tensor, torch.Tensor] | None:
    """The stops' torque (m, B) and dissipation −(θ̇ᵀτ + U̇) (B,), or None without stops.

    Beyond a limit, with penetration p: τ = push · [push p <= 0], push = −(k p + c |p| θ̇).
    Computed everywhere: within the limits p = 0 and τ = 0 exactly.
    """
    if s.stops is None:
        return None
    k, c = s.stops
    lower = constant([lo for lo, _ in s.limits], theta)
    upper = constant([hi for _, hi in s.limits], theta)
    p = theta - torch.minimum(torch.maximum(theta, lower), upper)
    push = -(k * p + c * p.abs() * dtheta)
    torque = push * (push * p <= 0)
    return torque, -((torque + k * p) * dtheta).sum(0)


__all__ = [
    "Kinematics",
    "constant",
    "identity",
    "planar_kinematics",
    "planar_plant",
    "stops",
    "times",
    "transpose",
]
