"""A URDF chain of revolute joints for a control kernel: frames, points, CRBA and RNEA in base coordinates.

The formulas of :class:`~vanet.dynamics.chain_dynamics.ChainDynamics` and
:class:`~vanet.dynamics.chain_points.ChainPoints`, over all joints at once (joint-first tensors,
(m, ..., B), the batch last as everywhere in the control kernels), with the structure's
constants (the joints' fixed frames X_k, axes a_k, the bodies' inertials) as Python floats and the sums over joints as products with constant triangular masks
(broadcast sums, no matrix-product or cumulative-sum calls):

.. math::
    ⁰T_k = ⁰T_{k−1} X_k Rot(a_k, θ_k),   Rot = 1 + sin θ K + (1 − cos θ) K²,  K = [a_k]×,
    ω_k = R_k a_k,  S_k = (ω_k; p_k × ω_k),
    X = p_k + R_k (a o_k),  ∂X/∂θ_j = ω_j × (X − p_j)  (j <= k),
    M_ij = S_i · I^c_j S_j  (i <= j, CRBA),   h_i = S_i · Σ_{k>=i} (I_k a_k + v_k ×* I_k v_k)  (RNEA),

with I_k body k's spatial inertia at the base's origin, I (ω; u) = (Φ ω + h × u; m u − h × ω)
(Φ its inertia about the origin, h = m c its first moment), I^c_j = Σ_{k>=j} I_k,
v_k = Σ_{j<=k} S_j θ̇_j and a_k = Σ_{j<=k} v_j ×_m S_j θ̇_j. Only the poses' running product is
a loop over the joints.
"""

from __future__ import annotations

from typing import NamedTuple

import torch

from vanet.kernels.control_plant import Kinematics, constant, identity, times, transpose
from vanet.kernels.control_structure import ControlStructure


class Frames(NamedTuple):
    """The bodies' frames in the base frame, joint first, batch last.

    Attributes:
        rotations: R_k, (m, 3, 3, B).
        origins: p_k, joint k's origin, (m, 3, B) [m].
        axes: ω_k = R_k a_k, (m, 3, B).
    """

    rotations: torch.Tensor
    origins: torch.Tensor
    axes: torch.Tensor


def _mv(a: torch.Tensor, v: torch.Tensor) -> torch.Tensor:
    """A v: (..., 3, 3, B), (..., 3, B) -> (..., 3, B) (either may be a constant)."""
    return (a * v[..., None, :, :]).sum(-2)


def _cross(u: torch.Tensor, v: torch.Tensor) -> torch.Tensor:
    """The cross product u × v over the axis before the batch (3)."""
    turn, back = [1, 2, 0], [2, 0, 1]
    return u[..., turn, :] * v[..., back, :] - u[..., back, :] * v[..., turn, :]


def _fmatmul(a: list[list[float]], b: list[list[float]]) -> list[list[float]]:
    return [[sum(a[i][k] * b[k][j] for k in range(3)) for j in range(3)] for i in range(3)]


def _running(tri: torch.Tensor, x: torch.Tensor) -> torch.Tensor:
    """Σ over the joints against a constant mask: out_k = Σ_j tri[k, j] x_j, x (m, ..., B)."""
    m = tri.shape[0]
    return (tri.reshape(m, m, *(1,) * (x.ndim - 1)) * x[None]).sum(1)


def frames(s: ControlStructure, theta: torch.Tensor) -> Frames:
    """The poses ⁰T_k = (R_k, p_k) and the joint axes ω_k at θ (m, B)."""
    trees, firsts, seconds, offsets, alongs = [], [], [], [], []
    for link in s.links:
        tree = [list(link[4 * i : 4 * i + 3]) for i in range(3)]
        axis = list(link[16:19])
        turn = [[0.0, -axis[2], axis[1]], [axis[2], 0.0, -axis[0]], [-axis[1], axis[0], 0.0]]
        trees.append(tree)
        firsts.append(_fmatmul(tree, turn))
        seconds.append(_fmatmul(firsts[-1], turn))
        offsets.append([link[3], link[7], link[11]])
        alongs.append([sum(tree[i][j] * axis[j] for j in range(3)) for i in range(3)])
    sin, omc = theta.sin()[:, None, None], (1 - theta.cos())[:, None, None]
    local = (
        constant(trees, theta) + sin * constant(firsts, theta) + omc * constant(seconds, theta)
    )  # X_k Rot(a_k, θ_k), (m, 3, 3, B)
    offset, along = constant(offsets, theta), constant(alongs, theta)  # (m, 3, 1)
    b = theta.shape[-1]
    rot = [local[0]]
    pos = [offset[0].expand(3, b)]
    axes = [along[0].expand(3, b)]
    for k in range(1, s.m):
        pos.append(pos[-1] + _mv(rot[-1], offset[k]))
        axes.append(_mv(rot[-1], along[k]))
        rot.append(times(rot[-1], local[k]))
    return Frames(torch.stack(rot, 0), torch.stack(pos, 0), torch.stack(axes, 0))


def chain_kinematics(s: ControlStructure, theta: torch.Tensor) -> Kinematics:
    """The subsystems' points (n, 3, B) and Jacobians (n, 3, m, B) on a chain; frames: :class:`Frames`."""
    fr = frames(s, theta)
    link = [int(p[0]) - 1 for p in s.points]
    index = torch.tensor(link, device=theta.device)
    reach = constant([list(p[1:]) for p in s.points], theta)  # a o_k, (n, 3, 1)
    x = fr.origins[index] + _mv(fr.rotations[index], reach)  # (n, 3, B)
    lever = x[:, None] - fr.origins[None]  # X − p_j, (n, m, 3, B)
    moves = constant([[[1.0] if j <= k else [0.0] for j in range(s.m)] for k in link], theta)
    cols = _cross(fr.axes[None], lever) * moves  # (n, m, 3, B)
    return Kinematics(x, cols.transpose(1, 2), (fr,))


def _apply(phi, first, mass, w, u) -> tuple[torch.Tensor, torch.Tensor]:
    """I (ω; u) = (Φ ω + h × u; m u − h × ω), joint by joint."""
    return _mv(phi, w) + _cross(first, u), mass * u - _cross(first, w)


def chain_plant(
    s: ControlStructure, frames_: tuple, dtheta: torch.Tensor
) -> tuple[torch.Tensor, torch.Tensor]:
    """M (m, m, B) by the CRBA and h (m, B) by the RNEA (θ̈ = 0, no gravity) of a chain."""
    (fr,) = frames_
    m, like = s.m, dtheta
    upper = constant([[1.0 if j >= k else 0.0 for j in range(m)] for k in range(m)], like)
    lower = upper.transpose(0, 1).contiguous()  # Σ_{j<=k}
    w, r = fr.axes, fr.rotations
    u = _cross(fr.origins, w)  # S_k = (ω_k; u_k), u_k = p_k × ω_k
    mass = constant([[link[19]] for link in s.links], like)  # m_k, (m, 1, 1)
    about = constant(
        [[list(lk[23 + 3 * i : 26 + 3 * i]) for i in range(3)] for lk in s.links], like
    )
    c = fr.origins + _mv(r, constant([list(lk[20:23]) for lk in s.links], like))  # centres of mass
    turned = times(times(r, about), transpose(r))  # R I_c Rᵀ
    eye = identity(3, like)
    square = (c * c).sum(-2)[:, None, None]
    phi = turned + mass[..., None] * (square * eye - c[:, :, None] * c[:, None, :])
    first = mass * c
    # CRBA: the composites I^c_j = Σ_{k>=j} I_k and M_ij = S_i · I^c_j S_j for i <= j
    masses = [link[19] for link in s.links]
    composite = constant([[sum(masses[j:])] for j in range(m)], like)  # Σ_{k>=j} m_k, (m, 1, 1)
    n_c, f_c = _apply(_running(upper, phi), _running(upper, first), composite, w, u)
    product = (w[:, None] * n_c[None]).sum(-2) + (u[:, None] * f_c[None]).sum(-2)
    mass_matrix = torch.where(upper.bool(), product, product.transpose(0, 1))
    # RNEA with θ̈ = 0: v_k = Σ_{j<=k} S_j θ̇_j, a_k = Σ_{j<=k} v_j ×_m S_j θ̇_j
    rate_w, rate_u = w * dtheta[:, None], u * dtheta[:, None]
    vel_w, vel_u = _running(lower, rate_w), _running(lower, rate_u)
    acc_w = _running(lower, _cross(vel_w, rate_w))
    acc_u = _running(lower, _cross(vel_w, rate_u) + _cross(vel_u, rate_w))
    n_a, f_a = _apply(phi, first, mass, acc_w, acc_u)
    n_v, f_v = _apply(phi, first, mass, vel_w, vel_u)
    torque = n_a + _cross(vel_w, n_v) + _cross(vel_u, f_v)  # I a + v ×* I v
    force = f_a + _cross(vel_w, f_v)
    coriolis = (w * _running(upper, torque)).sum(-2) + (u * _running(upper, force)).sum(-2)
    return mass_matrix, coriolis


__all__ = ["Frames", "chain_kinematics", "chain_plant", "frames"]
