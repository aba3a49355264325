"""The plant and the subsystems' points for a control kernel, entry by entry over the batch.

Every quantity is a Python list of (B,) tensors (or numbers, folded by :mod:`vanet.kernels.folding`),
written from a :class:`~vanet.kernels.control_structure.ControlStructure` whose constants are Python
floats. The formulas are those of the eager reference, term for term:

- a planar arm (:class:`~vanet.dynamics.planar_dynamics.PlanarDynamics`): φ = T θ,
  M_ij = Σ_{k>=i} Σ_{l>=j} A_kl cos(φ_k − φ_l), h = Tᵀ h_φ with
  h_φ,i = Σ_j A_ij sin(φ_i − φ_j) φ̇_j², A = Rᵀ diag(m) R + diag(I); the points
  X = P_{k−1} + a l_k (cos φ_k, sin φ_k) (20)-(23) and their Jacobians (columns j <= k:
  the 90-degree turn of X − P_{j−1}, and 1 for the link angle);
- a URDF chain (:class:`~vanet.dynamics.chain_dynamics.ChainDynamics`): the poses
  ⁰T_k = ⁰T_{k−1} X_k Rot(a_k, θ_k), the axes S_k = (ω_k; p_k × ω_k), the bodies' spatial
  inertias at the base's origin, the CRBA M_ij = S_i · I^c_j S_j (i <= j) and the RNEA
  h_i = S_i · Σ_{k>=i} (I_k a_k + v_k ×* I_k v_k); the points X = p_k + R_k (a o_k) and
  ∂X/∂θ_j = ω_j × (X − p_j) (:class:`~vanet.dynamics.chain_points.ChainPoints`);
- the joint stops (:class:`~vanet.dynamics.planar_dynamics.JointStops`).
"""

from __future__ import annotations

from typing import NamedTuple

import torch

from vanet.kernels import folding as fo
from vanet.kernels.control_structure import ControlStructure
from vanet.kernels.folding import Entry, Vector

Columns = list[torch.Tensor]


class Kinematics(NamedTuple):
    """The points and their Jacobians at one θ, and what the plant shares with them.

    Attributes:
        points: n lists of l entries X_v^i.
        jacobian: n × l × m entries ∂X_v^i/∂θ.
        frames: The plant's frames at θ (planar: φ; chain: the poses and axes).
    """

    points: list[Vector]
    jacobian: list[list[Vector]]
    frames: tuple


# ----------------------------------------------------------------------------------------------
# A planar arm


def planar_kinematics(s: ControlStructure, theta: Columns) -> Kinematics:
    """The subsystems' points and Jacobians on a planar arm ((20)-(23)); frames: φ, joints."""
    m = s.m
    phi: Columns = []
    for j in range(m):
        phi.append(theta[0] if j == 0 else phi[-1] + theta[j])
    cos, sin = [p.cos() for p in phi], [p.sin() for p in phi]
    joints: list[Vector] = [[0.0, 0.0]]
    for j, length in enumerate(s.lengths):
        last = joints[-1]
        joints.append(
            [fo.add(last[0], fo.mul(length, cos[j])), fo.add(last[1], fo.mul(length, sin[j]))]
        )
    points, jacobian = [], []
    for link, at in s.points:
        k = int(link) - 1
        reach = at * s.lengths[k]
        x = [
            fo.add(joints[k][0], fo.mul(reach, cos[k])),
            fo.add(joints[k][1], fo.mul(reach, sin[k])),
        ]
        rows: list[Vector] = [[], []]
        for j in range(m):
            if j <= k:
                rows[0].append(fo.neg(fo.sub(x[1], joints[j][1])))
                rows[1].append(fo.sub(x[0], joints[j][0]))
            else:
                rows[0].append(0.0)
                rows[1].append(0.0)
        if s.orientation:
            x.append(phi[k])
            rows.append([1.0 if j <= k else 0.0 for j in range(m)])
        points.append(x)
        jacobian.append(rows)
    return Kinematics(points, jacobian, (phi, joints))


def _planar_constants(s: ControlStructure) -> list[list[float]]:
    """A = Rᵀ diag(m) R + diag(I), R_ki the lever of link i's angle on link k's centre of mass."""
    m = s.m
    length = [lk[0] for lk in s.links]
    mass = [lk[1] for lk in s.links]
    com = [lk[2] for lk in s.links]
    inertia = [lk[3] for lk in s.links]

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
    s: ControlStructure, frames: tuple, dtheta: Columns
) -> tuple[list[Vector], Vector]:
    """M (m × m entries, symmetric) and h (m) of a planar arm at its frames (φ, ...) and θ̇."""
    phi = frames[0]
    m = s.m
    a = _planar_constants(s)
    cdiff: dict[tuple[int, int], Entry] = {}
    sdiff: dict[tuple[int, int], Entry] = {}
    for k in range(m):
        cdiff[k, k], sdiff[k, k] = 1.0, 0.0
        for j in range(k):
            diff = phi[k] - phi[j]
            cdiff[k, j] = cdiff[j, k] = diff.cos()
            sdiff[k, j] = diff.sin()
            sdiff[j, k] = -sdiff[k, j]
    x = [[fo.mul(a[k][j], cdiff[k, j]) for j in range(m)] for k in range(m)]
    suffix = [[fo.add(*x[k][j:]) for j in range(m)] for k in range(m)]  # Σ_{l>=j} X_kl
    mass: list[Vector] = [[0.0] * m for _ in range(m)]
    for i in range(m):
        for j in range(i, m):
            mass[i][j] = mass[j][i] = fo.add(*(suffix[k][j] for k in range(i, m)))
    rate: Columns = []
    for j in range(m):
        rate.append(dtheta[0] if j == 0 else rate[-1] + dtheta[j])  # φ̇
    square = [r * r for r in rate]
    h_phi = [
        fo.add(*(fo.mul(fo.mul(a[i][j], sdiff[i, j]), square[j]) for j in range(m)))
        for i in range(m)
    ]
    coriolis = [fo.add(*h_phi[k:]) for k in range(m)]
    return mass, coriolis


# ----------------------------------------------------------------------------------------------
# A URDF chain of revolute joints


def _hat(a: list[float]) -> list[list[float]]:
    return [[0.0, -a[2], a[1]], [a[2], 0.0, -a[0]], [-a[1], a[0], 0.0]]


def _fmatmul(a: list[list[float]], b: list[list[float]]) -> list[list[float]]:
    return [[sum(a[i][k] * b[k][j] for k in range(3)) for j in range(3)] for i in range(3)]


def chain_frames(
    s: ControlStructure, theta: Columns
) -> tuple[list[list[Vector]], list[Vector], list[Vector]]:
    """The poses (R_k, p_k) and joint axes ω_k = R_k a_k of the bodies, in the base frame."""
    rot: list[list[Vector]] = []
    pos: list[Vector] = []
    omega: list[Vector] = []
    r_prev: list[Vector] = [[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]]
    p_prev: Vector = [0.0, 0.0, 0.0]
    for k, link in enumerate(s.links):
        tree = [list(link[4 * i : 4 * i + 3]) for i in range(3)]
        offset = [link[3], link[7], link[11]]
        axis = list(link[16:19])
        turn = _hat(axis)
        first, second = _fmatmul(tree, turn), _fmatmul(tree, _fmatmul(turn, turn))
        sin, omc = theta[k].sin(), 1 - theta[k].cos()
        local = [
            [
                fo.add(tree[i][j], fo.mul(first[i][j], sin), fo.mul(second[i][j], omc))
                for j in range(3)
            ]
            for i in range(3)
        ]
        p = fo.vadd(p_prev, fo.matvec(r_prev, offset))
        r = fo.matmul(r_prev, local)
        omega.append(
            fo.matvec(r_prev, [sum(tree[i][j] * axis[j] for j in range(3)) for i in range(3)])
        )
        rot.append(r)
        pos.append(p)
        r_prev, p_prev = r, p
    return rot, pos, omega


def chain_kinematics(s: ControlStructure, theta: Columns) -> Kinematics:
    """The subsystems' points and Jacobians on a chain; frames: (R, p, ω)."""
    rot, pos, omega = chain_frames(s, theta)
    points, jacobian = [], []
    for link, *reach in s.points:
        k = int(link) - 1
        x = fo.vadd(pos[k], fo.matvec(rot[k], list(reach)))
        cols = [
            fo.cross(omega[j], fo.vsub(x, pos[j])) if j <= k else [0.0, 0.0, 0.0]
            for j in range(s.m)
        ]
        points.append(x)
        jacobian.append(fo.transpose(cols))
    return Kinematics(points, jacobian, (rot, pos, omega))


class _Inertia(NamedTuple):
    """A spatial inertia at the base's origin: Φ (3 × 3), first moment h = m c, mass m."""

    phi: list[Vector]
    first: Vector
    mass: float

    def apply(self, v: Vector) -> Vector:
        """I (ω; u) = (Φ ω + h × u; m u − h × ω)."""
        w, u = v[:3], v[3:]
        return fo.vadd(fo.matvec(self.phi, w), fo.cross(self.first, u)) + fo.vsub(
            fo.scale(self.mass, u), fo.cross(self.first, w)
        )


def _body_inertias(s: ControlStructure, rot, pos) -> list[_Inertia]:
    out = []
    for k, link in enumerate(s.links):
        mass, com = link[19], list(link[20:23])
        about = [list(link[23 + 3 * i : 26 + 3 * i]) for i in range(3)]
        c = fo.vadd(pos[k], fo.matvec(rot[k], com))
        turned = fo.matmul(fo.matmul(rot[k], about), fo.transpose(rot[k]))  # R I_c Rᵀ
        square = fo.dot(c, c)
        phi = [
            [fo.add(turned[i][j], fo.mul(mass, fo.sub(square if i == j else 0.0, fo.mul(c[i], c[j]))))
             for j in range(3)]
            for i in range(3)
        ]  # fmt: skip
        out.append(_Inertia(phi, fo.scale(mass, c), mass))
    return out


def _cross_motion(v: Vector, w: Vector) -> Vector:
    """The motion cross product v ×_m w = (ω × ω'; ω × u' + u × ω')."""
    return fo.cross(v[:3], w[:3]) + fo.vadd(fo.cross(v[:3], w[3:]), fo.cross(v[3:], w[:3]))


def _cross_force(v: Vector, f: Vector) -> Vector:
    """The force cross product v ×* f = (ω × n + u × F; ω × F)."""
    return fo.vadd(fo.cross(v[:3], f[:3]), fo.cross(v[3:], f[3:])) + fo.cross(v[:3], f[3:])


def chain_plant(s: ControlStructure, frames: tuple, dtheta: Columns) -> tuple[list[Vector], Vector]:
    """M (CRBA) and h (RNEA with θ̈ = 0, no gravity) of a chain at its frames and θ̇."""
    rot, pos, omega = frames
    m = s.m
    axes = [w + fo.cross(p, w) for w, p in zip(omega, pos)]  # S_k = (ω; p × ω)
    bodies = _body_inertias(s, rot, pos)
    composite = [bodies[-1]]
    for body in reversed(bodies[:-1]):
        c = composite[0]
        phi = [fo.vadd(a, b) for a, b in zip(body.phi, c.phi)]
        composite.insert(0, _Inertia(phi, fo.vadd(body.first, c.first), body.mass + c.mass))
    mass: list[Vector] = [[0.0] * m for _ in range(m)]
    for j in range(m):
        force = composite[j].apply(axes[j])
        for i in range(j + 1):
            mass[i][j] = mass[j][i] = fo.dot(axes[i], force)
    vel: Vector = [0.0] * 6
    acc: Vector = [0.0] * 6
    forces = []
    for k in range(m):
        rate = fo.scale(dtheta[k], axes[k])
        vel = fo.vadd(vel, rate)
        acc = fo.vadd(acc, _cross_motion(vel, rate))
        forces.append(fo.vadd(bodies[k].apply(acc), _cross_force(vel, bodies[k].apply(vel))))
    total: Vector = [0.0] * 6
    coriolis: Vector = [0.0] * m
    for i in reversed(range(m)):
        total = fo.vadd(total, forces[i])
        coriolis[i] = fo.dot(axes[i], total)
    return mass, coriolis


# ----------------------------------------------------------------------------------------------
# Either plant, and the stops


def kinematics(s: ControlStructure, theta: Columns) -> Kinematics:
    """The subsystems' points and Jacobians, and the plant's frames, at θ."""
    return planar_kinematics(s, theta) if s.plant == "planar" else chain_kinematics(s, theta)


def plant(s: ControlStructure, frames: tuple, dtheta: Columns) -> tuple[list[Vector], Vector]:
    """M and h at the frames of :func:`kinematics` and θ̇."""
    return (
        planar_plant(s, frames, dtheta) if s.plant == "planar" else chain_plant(s, frames, dtheta)
    )


def stops(
    s: ControlStructure, theta: Columns, dtheta: Columns
) -> tuple[Columns, torch.Tensor] | None:
    """The stops' torque (m) and dissipation −(θ̇ᵀτ + U̇) (B,), or None without stops.

    Beyond a limit, with penetration p: τ = push · [push p <= 0], push = −(k p + c |p| θ̇).
    Computed everywhere: within the limits p = 0 and τ = 0 exactly.
    """
    if s.stops is None:
        return None
    k, c = s.stops
    torque, power = [], []
    for j, (lo, hi) in enumerate(s.limits):
        p = theta[j] - theta[j].clamp(lo, hi)
        push = -(k * p + c * p.abs() * dtheta[j])
        tau = push * (push * p <= 0)
        torque.append(tau)
        power.append((tau + k * p) * dtheta[j])
    total = power[0]
    for x in power[1:]:
        total = total + x
    return torque, -total


__all__ = [
    "Kinematics",
    "chain_frames",
    "chain_kinematics",
    "chain_plant",
    "kinematics",
    "planar_kinematics",
    "planar_plant",
    "plant",
    "stops",
]
