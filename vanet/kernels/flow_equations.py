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

from collections.abc import Sequence
from typing import NamedTuple

import torch

from vanet.kernels import flow_columns as col
from vanet.kernels.flow_columns import Num, add, dot, mul, sub, total
from vanet.kernels.flow_kinematics import Kin, kinematics
from vanet.kernels.flow_spec import FlowSpec


class Plan(NamedTuple):
    """The step's plan: targets and weights (n, l) and, on pose coordinates, R* = exp φ* (n)."""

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
    """The recorded coordinates (n, l): X, or (p, log R) on pose coordinates."""
    if spec.kinematics != "pose":
        return kin.x
    return [list(x) + col.log(r) for x, r in zip(kin.x, kin.rot)]


def plan(spec: FlowSpec, x: list, kin: Kin, anchors: list, weights: list, floors: list) -> Plan:
    """Each planner's target and weights from its own point (:mod:`vanet.planning.planners`).

    Args:
        x: (n, l) the points' coordinates (:func:`points`).
        kin: Their kinematics (pose: the frames).
        anchors: (n, l) columns: the planners' fixed targets (goal, initial point, origin).
        weights: (n, l) columns: w of W = diag(w).
        floors: (n,) columns: the inverse-distance schedule's floor.
    """
    targets = [[a if fixed else xc for a, xc, fixed in zip(anc, xi, row)]
               for anc, xi, row in zip(anchors, x, spec.anchored)]  # fmt: skip
    out_w = []
    goal_rot = []
    for i, (t, xi, w) in enumerate(zip(targets, x, weights)):
        if spec.kinematics == "pose":
            goal = col.exp(t[3:])
            goal_rot.append(goal)
        if not spec.inverse[i]:
            out_w.append(list(w))
            continue
        if spec.kinematics != "pose":
            dist = col.tensor(col.norm([sub(a, b) for a, b in zip(t, xi)])).clamp_min(floors[i])
            out_w.append([c / dist for c in w])
            continue
        dist = col.tensor(col.norm([sub(a, b) for a, b in zip(t[:3], xi[:3])]))
        dist = dist.clamp_min(floors[i])
        turn = torch.clamp_min(col.angle(col.matmul(col.transpose(kin.rot[i]), goal)), floors[i])
        out_w.append([c / dist for c in w[:3]] + [c / turn for c in w[3:]])
    return Plan(targets, out_w, goal_rot)


def residual(spec: FlowSpec, kin: Kin, pl: Plan) -> tuple[list, list]:
    """Each point's e (n, l) and J̃ (n, l, m): X* − X and J_v, or the pose error and J̃."""
    if spec.kinematics != "pose":
        e = [[sub(t, x) for t, x in zip(ti, xi)] for ti, xi in zip(pl.targets, kin.x)]
        return e, kin.jac
    es, jts = [], []
    for t, p, rot, jp, body, goal in zip(
        pl.targets, kin.x, kin.rot, kin.jac, kin.body, pl.goal_rot
    ):
        e_r = col.log(col.matmul(col.transpose(rot), goal))
        turn = col.matmul(col.left_jacobian_inverse(e_r), body)
        es.append([sub(a, b) for a, b in zip(t[:3], p)] + e_r)
        jts.append(list(jp) + turn)
    return es, jts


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
    e, jt = residual(spec, kin, pl)
    lam_delta: list[Num] = [0.0] * m
    delta: list[Num] = [0.0] * m
    gn: list[list[Num]] = [[0.0] * m for _ in range(m)]
    energy, errors = [], []
    for ei, ji, wi, li in zip(e, jt, pl.weights, lam):
        we = [mul(w, x) for w, x in zip(wi, ei)]
        energy.append(mul(0.5, dot(we, ei)))
        lam_w = [mul(li, w) for w in wi]
        lam_we = [mul(a, x) for a, x in zip(lam_w, ei)]
        for j in range(m):
            rows = [r[j] for r in ji]
            lam_delta[j] = add(lam_delta[j], dot(lam_we, rows))
            delta[j] = add(delta[j], dot(we, rows))
        if full:
            for a in range(m):
                scaled_rows = [mul(lw, r[a]) for lw, r in zip(lam_w, ji)]
                for b in range(a + 1):
                    gn[a][b] = add(gn[a][b], dot(scaled_rows, [r[b] for r in ji]))
            errors.append(col.norm([torch.where(w > 0, x, 0.0) for w, x in zip(wi, ei)]))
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
