"""Points and Jacobians in columns: the networks' closed forms, unrolled for one structure.

- ``planar``: the sinusoidal form of :mod:`vanet.networks.cumulative` (the planar arm, Fig. 5(a),
  Fig. 5(b)): x_i = Σ_k C_ik (cos φ_k, sin φ_k), φ_k = Σ_{j<=k} θ_j, with the Jacobian
  ∂x_i/∂θ_j = −Σ_{k>=j} C_ik sin φ_k, ∂y_i/∂θ_j = Σ_{k>=j} C_ik cos φ_k.
- ``chain``: :func:`vanet.networks.spatial.chain_kinematics`: R_j = R_{j-1} R̄_{j-1} Rot(a_j, θ_j),
  x^{j+1} = x^j + R_j o_j, a point x^k + a R_k o_k, Jacobian column j <= k: ω_j × (X − x^j).
- ``pose``: the chain's frames for :class:`vanet.generation.pose.PoseGroup`: position p, rotation
  R (the link's frame, the end frame for the end-effector), J_p and the joint axes ω_j (J_ω).
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from typing import Any, NamedTuple

import torch

from vanet.kernels.flow_columns import Num, add, cross, matmul, matvec, mul, sub, total
from vanet.kernels.flow_spec import FlowSpec


class Kin(NamedTuple):
    """The kinematics of every point at one θ, in columns.

    Attributes:
        x: (n, l) or, for ``pose``, (n, 3) positions.
        jac: (n, l, m) or (n, 3, m) ∂x/∂θ.
        rot: ``pose``: (n, 3, 3) the points' frames R; else empty.
        omega: ``pose``: (m, 3) the joint axes ω_j in the base frame (column j of a point on
            link k's J_ω for j <= k); else empty.
    """

    x: list
    jac: list
    rot: list
    omega: list


def kinematics(spec: FlowSpec, theta: Sequence[torch.Tensor]) -> Kin:
    """The points' :class:`Kin` at θ (m columns)."""
    if spec.kinematics == "planar":
        return _planar(spec, theta)
    return _chain(spec, theta)


def _planar(spec: FlowSpec, theta: Sequence[torch.Tensor]) -> Kin:
    assert spec.coefficients is not None
    m = spec.m
    phi: list[torch.Tensor] = []
    for j in range(m):
        phi.append(theta[j] if j == 0 else phi[-1] + theta[j])
    cos, sin = [p.cos() for p in phi], [p.sin() for p in phi]
    xs, jacs = [], []
    for i, row in enumerate(spec.coefficients):
        x = total([mul(c, v) for c, v in zip(row, cos)])
        y = total([mul(c, v) for c, v in zip(row, sin)])
        jx: list[Num] = [0.0] * m
        jy: list[Num] = [0.0] * m
        run_s: Num = 0.0
        run_c: Num = 0.0
        for j in reversed(range(m)):  # Σ_{k>=j}
            run_s = add(run_s, mul(row[j], sin[j]))
            run_c = add(run_c, mul(row[j], cos[j]))
            jx[j], jy[j] = mul(-1.0, run_s), run_c
        point, jac = [x, y], [jx, jy]
        if spec.angle_links is not None:  # the link's angle φ_k, ∂φ_k/∂θ_j = 1 for j <= k
            k = spec.angle_links[i]
            point.append(phi[k])
            jac.append([1.0 if j <= k else 0.0 for j in range(m)])
        xs.append(point)
        jacs.append(jac)
    return Kin(xs, jacs, [], [])


def _chain(spec: FlowSpec, theta: Sequence[torch.Tensor]) -> Kin:
    geo = spec.chain
    assert geo is not None
    m = spec.m
    frames, omega, origins, reach = [], [], [], []
    rot: list | None = None
    origin: list[Num] = list(geo.base)
    for j in range(m):
        s, c1 = theta[j].sin(), 1.0 - theta[j].cos()
        p0, p1, p2 = geo.basis[j]
        turn = [[total([p0[r][q], mul(p1[r][q], s), mul(p2[r][q], c1)]) for q in range(3)]
                for r in range(3)]  # fmt: skip
        rot = turn if rot is None else matmul(rot, turn)
        frames.append(rot)
        omega.append(matvec(rot, geo.axes[j]))
        step = matvec(rot, geo.offsets[j])
        origins.append(origin)
        reach.append(step)
        origin = [add(o, r) for o, r in zip(origin, step)]
    xs, jacs, rots = [], [], []
    for i, (k, a) in enumerate(zip(spec.links, spec.at)):
        x = [add(o, mul(a, r)) for o, r in zip(origins[k], reach[k])]
        cols = [cross(omega[j], [sub(xi, oi) for xi, oi in zip(x, origins[j])]) if j <= k
                else [0.0, 0.0, 0.0] for j in range(m)]  # fmt: skip
        jac = [[cols[j][r] for j in range(m)] for r in range(3)]
        if spec.kinematics == "chain":
            xs.append(x[: spec.l])
            jacs.append(jac[: spec.l])
            continue
        frame = matmul(frames[m - 1], [list(r) for r in geo.end]) if spec.ends[i] else frames[k]
        xs.append(x)
        jacs.append(jac)
        rots.append(frame)
    return Kin(xs, jacs, rots, omega if spec.kinematics == "pose" else [])


def tree_map(fn: Callable[..., Any], *trees: Any) -> Any:
    """``fn`` applied leaf by leaf to nested lists of the same shape (NamedTuples kept)."""
    first = trees[0]
    if isinstance(first, tuple) and hasattr(first, "_fields"):
        return type(first)(*(tree_map(fn, *parts) for parts in zip(*trees)))
    if isinstance(first, list):
        return [tree_map(fn, *parts) for parts in zip(*trees)]
    return fn(*trees)


def select(ok: torch.Tensor, new: Any, old: Any) -> Any:
    """``new`` where ``ok`` else ``old``, leaf by leaf (equal constants stay constants)."""

    def pick(a: Num, b: Num) -> Num:
        if not isinstance(a, torch.Tensor) and not isinstance(b, torch.Tensor) and a == b:
            return a
        return torch.where(ok, a, b)

    return tree_map(pick, new, old)
