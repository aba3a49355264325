r"""The flow (4)-(9) of one structure in columns: plans, residuals, the sums, A, λ̇, V.

The same equations as :class:`vanet.generation.flow.Motion` (the reference), for the points of a
:class:`~vanet.kernels.flow_spec.FlowSpec`: per point the residual e^k and its Jacobian J̃^k
(X* − X and J_v, or the pose error and J̃ of :mod:`vanet.generation.pose`), the partial sums
Σ λ^k δ^k, Σ δ^k, Σ E^k, Σ λ^k E^k and the Gauss-Newton matrix Σ λ^k J̃^kᵀ W^k J̃^k, then

.. math::
    p = Δ^TΛ + θ(0) − θ, \quad A = \frac{½ |Δ^TΛ|^2 + |δ| |θ(0) − θ|}{|ḡ' p|^2}, \quad
    u̇ = η A ḡ' p, \quad λ̇ = η |δ| |θ(0) − θ| / Σ_k E^k, \quad V = Σ λ^k E^k + ½ |θ(0) − θ|^2.

Every quantity is a list of (W,) columns (:mod:`vanet.kernels.flow_columns`).
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from typing import NamedTuple

import torch

from vanet.kernels import flow_columns as col
from vanet.kernels.flow_columns import Num, add, dot, mul, sub, total
from vanet.kernels.flow_kinematics import Kin, kinematics
from vanet.kernels.flow_spec import FlowSpec


class Plan(NamedTuple):
    """The step's plan: targets (n, l) and weights (n, l) and, on pose coordinates, R* (n)."""

    targets: list
    weights: list
    goal_rot: list


class Slope(NamedTuple):
    """What a step's proposal needs at a state: its kinematics, θ, (u̇, Λ̇), V and Σ E."""

    kin: Kin
    theta: list
    ydot: list
    V: torch.Tensor
    sum_e: Num


class Flow(NamedTuple):
    """The motion equations at one state for one plan (:class:`vanet.generation.flow.Flow`)."""

    slope: Slope
    stiff: list  # (m, m) ∂u̇/∂u, Gauss-Newton
    grad: list  # (m,) ∂V/∂u
    A: torch.Tensor
    at_rest: torch.Tensor
    blocked: torch.Tensor
    delta: Num
    E: list  # (n,)
    error: list  # (n,)


def output(spec: FlowSpec, u: Sequence[torch.Tensor]) -> list[torch.Tensor]:
    """θ = ḡ(u) (24): r/2 sin u + r/2 + θ_min."""
    return [half * torch.sin(x) + half + lo for x, half, lo in zip(u, spec.half, spec.lo)]


def points(spec: FlowSpec, kin: Kin) -> list:
    """The recorded coordinates: X (n, l), or on pose coordinates (p, R) (n, 12), R row by row.

    The logarithm of R, the rotation vector of the record, is taken once after the run.
    """
    if spec.kinematics != "pose":
        return kin.x
    return [list(x) + [v for row in r for v in row] for x, r in zip(kin.x, kin.rot)]


def plan(spec: FlowSpec, kin: Kin, anchors: list, weights: list, floors: list) -> Plan:
    """Each planner's target and weights from its own point (:mod:`vanet.planning.planners`).

    A coordinate the planner does not fix is the point's own (a pose planner's free part); on
    pose coordinates a free orientation's R* is the point's R (its recorded φ* is filled in after
    the run), a fixed one's comes with the anchors.

    Args:
        kin: The points' kinematics.
        anchors: (n, l) columns, the planners' fixed targets (goal, initial point, origin); on
            pose coordinates (n, l + 9), R* = exp φ* row by row after them.
        weights: (n, l) columns: w of W = diag(w).
        floors: (n,) columns: the inverse-distance schedule's floor.
    """
    pose = spec.kinematics == "pose"
    targets, out_w, goal_rot = [], [], []
    for i, (anc, xi, w, fixed) in enumerate(zip(anchors, kin.x, weights, spec.anchored)):
        own = list(xi) + [0.0] * (spec.l - len(xi))  # pose: φ of a free part comes after the run
        t = [a if f else c for a, c, f in zip(anc, own, fixed)]
        targets.append(t)
        if pose:
            goal_rot.append(_rows3(anc[spec.l :]) if fixed[3] else kin.rot[i])
        if not spec.inverse[i]:
            out_w.append(list(w))
            continue
        dist = col.tensor(col.norm([sub(a, b) for a, b in zip(t[:3], xi[:3])] if pose else
                                   [sub(a, b) for a, b in zip(t, xi)]))  # fmt: skip
        dist = dist.clamp_min(floors[i])
        if not pose:
            out_w.append([c / dist for c in w])
            continue
        rel = col.matmul(col.transpose(kin.rot[i]), goal_rot[i])
        turn = col.angle(rel).clamp_min(floors[i])
        out_w.append([c / dist for c in w[:3]] + [c / turn for c in w[3:]])
    return Plan(targets, out_w, goal_rot)


def _rows3(flat: list) -> list:
    return [flat[0:3], flat[3:6], flat[6:9]]


class Residual(NamedTuple):
    """A point's error e (l,) and its Jacobian J̃ = −∂e/∂θ.

    ``rows`` (l, m) where asked for, and ``project(v)`` = J̃ᵀ v (m,), without forming J̃ on pose
    coordinates.
    """

    e: list
    rows: list | None
    project: Callable[[list], list]


def residual(spec: FlowSpec, kin: Kin, pl: Plan, i: int, full: bool) -> Residual:
    """Point ``i``'s residual: X* − X and J_v, or the pose error and J̃ (:mod:`vanet.generation.pose`).

    On pose coordinates J̃ = (J_p; J_l(e_R)^{-1} Rᵀ J_ω), so J̃ᵀ v = J_pᵀ v_p + J_ωᵀ R J_l^{-ᵀ} v_R:
    a product with the joint axes, no Rᵀ J_ω needed for the slope.
    """
    m = spec.m
    if spec.kinematics != "pose":
        e = [sub(t, x) for t, x in zip(pl.targets[i], kin.x[i])]
        jac = kin.jac[i]
        return Residual(e, jac, lambda v: [dot(v, [r[j] for r in jac]) for j in range(m)])
    rot, jp, link = kin.rot[i], kin.jac[i], spec.links[i]
    e_r = col.log(col.matmul(col.transpose(rot), pl.goal_rot[i]))
    inv = col.left_jacobian_inverse(e_r)
    e = [sub(a, b) for a, b in zip(pl.targets[i][:3], kin.x[i])] + e_r

    def project(v: list) -> list:
        turn = col.matvec(rot, col.matvec(col.transpose(inv), v[3:]))  # R J_l^{-ᵀ} v_R
        lin = [dot(v[:3], [r[j] for r in jp]) for j in range(m)]
        return [add(a, dot(kin.omega[j], turn)) if j <= link else a for j, a in enumerate(lin)]

    rows = None
    if full:
        back = col.transpose(rot)
        body = [col.matvec(back, kin.omega[j]) if j <= link else [0.0] * 3 for j in range(m)]
        rows = list(jp) + col.matmul(inv, [[body[j][r] for j in range(m)] for r in range(3)])
    return Residual(e, rows, project)


def flow(
    spec: FlowSpec,
    u: Sequence[torch.Tensor],
    lam: Sequence[torch.Tensor],
    kin: Kin,
    pl: Plan,
    theta0: Sequence[torch.Tensor],
    free: Sequence[torch.Tensor],
    full: bool = True,
) -> Flow | Slope:
    """Eqs. (4)-(9) at (u, Λ) with the kinematics ``kin`` there.

    Returns:
        A :class:`Flow`, or the :class:`Slope` without ``full``.
    """
    m = spec.m
    eta, quadratic = spec.option("eta"), spec.option("gain") == "quadratic"
    lam_delta: list[Num] = [0.0] * m
    delta: list[Num] = [0.0] * m
    gn: list[list[Num]] = [[0.0] * m for _ in range(m)]
    energy, errors = [], []
    for i, (wi, li) in enumerate(zip(pl.weights, lam)):
        res = residual(spec, kin, pl, i, full)
        we = [mul(w, x) for w, x in zip(wi, res.e)]
        energy.append(mul(0.5, dot(we, res.e)))
        own = res.project(we)  # δ^k (12)
        lam_delta = [add(a, mul(li, b)) for a, b in zip(lam_delta, own)]
        delta = [add(a, b) for a, b in zip(delta, own)]
        if full:
            assert res.rows is not None
            lam_w = [mul(li, w) for w in wi]
            for a in range(m):
                scaled_rows = [mul(lw, r[a]) for lw, r in zip(lam_w, res.rows)]
                for b in range(a + 1):
                    gn[a][b] = add(gn[a][b], dot(scaled_rows, [r[b] for r in res.rows]))
            errors.append(col.norm([torch.where(w > 0, x, 0.0) for w, x in zip(wi, res.e)]))
    sum_e = total(energy)
    lam_e = total([mul(li, ek) for li, ek in zip(lam, energy)])
    theta = output(spec, u)
    d = [sub(a, b) for a, b in zip(theta0, theta)]
    p = [add(a, b) for a, b in zip(lam_delta, d)]
    slope = [half * torch.cos(x) for x, half in zip(u, spec.half)]
    scaled = [s * f for s, f in zip(slope, free)]
    gp = [s * q for s, q in zip(scaled, p)]
    n_ld, n_delta, n_d = col.norm(lam_delta), col.norm(delta), col.norm(d)
    num = add(mul(0.5, mul(n_ld, n_ld)) if quadratic else mul(0.5, n_ld), mul(n_delta, n_d))
    gp2 = dot(gp, gp)
    assert isinstance(gp2, torch.Tensor)
    ratio = num / gp2
    gain = torch.where(gp2 > 0, ratio, 0.0)
    sum_e_t = col.as_column(sum_e, gp2)
    dlam = torch.where(sum_e_t > 0, mul(n_delta, n_d) / sum_e_t, 0.0)
    ydot = [gain * g for g in gp] + [dlam] * len(lam)
    if eta != 1.0:
        ydot = [eta * v for v in ydot]
    V = add(lam_e, mul(0.5, dot(d, d)))
    assert isinstance(V, torch.Tensor)
    sl = Slope(kin, theta, ydot, V, sum_e)
    if not full:
        return sl
    g = -gain if eta == 1.0 else -eta * gain
    stiff = [[g * (scaled[a] * add(gn[a][b], 1.0 if a == b else 0.0) * scaled[b])
              for b in range(a + 1)] for a in range(m)]  # fmt: skip
    forces = add(n_ld, n_d)
    half_r = max(spec.half)
    free_p = col.tensor(col.norm([f * q for f, q in zip(free, p)]))
    return Flow(
        sl,
        stiff=stiff,
        grad=[-(s * q) for s, q in zip(slope, p)],
        A=torch.where(torch.isnan(ratio), 0.0, ratio),
        at_rest=(forces > 0) & (gp2 * spec.option("trap_gain") <= (half_r * forces) ** 2),
        blocked=free_p > spec.blocked * forces,
        delta=n_delta,
        E=energy,
        error=errors,
    )


def evaluate(spec: FlowSpec, y: Sequence[torch.Tensor], pl: Plan, theta0, free) -> Slope:
    """The :class:`Slope` at state ``y`` (m + n columns) for the step's plan."""
    u = y[: spec.m]
    kin = kinematics(spec, output(spec, u))
    out = flow(spec, u, y[spec.m :], kin, pl, theta0, free, full=False)
    assert isinstance(out, Slope)
    return out
