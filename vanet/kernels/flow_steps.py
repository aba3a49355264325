"""One try of a step in columns, and the next step size, of every integrator of the flow.

The integrators of :data:`vanet.integrators.INTEGRATORS` and the equilibrium mode's step
(:mod:`vanet.generation.equilibrium`), with their step-size rules.

Each ``attempt`` returns the proposed state, the :class:`~vanet.kernels.flow_equations.Slope`
there and the scaled local error (0 without an estimate), as the eager integrators' ``step``; the
m × m systems (I − h S) are symmetric positive definite (S = −η A ḡ'(Σ λ J̃ᵀ W J̃ + I) ḡ', A >= 0)
and are solved by an unrolled Cholesky factorisation where the eager ones call LU.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from typing import NamedTuple

import torch

from vanet.integrators import GROW, INTEGRATORS, SAFETY, SHRINK, ExplicitRK, RosenbrockW
from vanet.kernels import flow_columns as col
from vanet.kernels.flow_columns import Num, add, mul, sub, total
from vanet.kernels.flow_equations import Flow, Slope
from vanet.kernels.flow_spec import FlowSpec

Evaluate = Callable[[list], Slope]


def _weighted(h: torch.Tensor, weights: Sequence[float], ks: Sequence[list]) -> list:
    """H Σ_i w_i k_i over the non-zero weights, per column."""
    out = []
    for c in range(len(ks[0])):
        terms = [mul(w, k[c]) for w, k in zip(weights, ks) if w != 0.0]
        acc: Num = terms[0] if terms else 0.0
        for t in terms[1:]:
            acc = acc + t
        out.append(mul(h, acc))
    return out


def _norm(spec: FlowSpec, diff: Sequence[Num], y: Sequence, y_new: Sequence) -> torch.Tensor:
    """max_j |diff_j| / (atol + rtol max(|u_j|, |u_new_j|)) over the controlled u."""
    atol, rtol = spec.option("atol"), spec.option("rtol")
    out = None
    for dj, a, b in zip(diff, y, y_new):
        q = col.tensor(dj).abs() / (atol + rtol * torch.maximum(torch.abs(a), torch.abs(b)))
        out = q if out is None else torch.maximum(out, q)
    assert out is not None
    return out


def _lhs(stiff: list, hg: torch.Tensor) -> list:
    """I − hγ S (lower triangle)."""
    return [[sub(1.0 if a == b else 0.0, hg * s) for b, s in enumerate(row)] for a, row in
            enumerate(stiff)]  # fmt: skip


def implicit_euler(spec, evaluate: Evaluate, y: list, fl: Flow, h: torch.Tensor, ydot=None):
    """Linearly implicit Euler (:class:`vanet.integrators.ImplicitEuler`)."""
    m = spec.m
    ydot = fl.slope.ydot if ydot is None else ydot
    factor = col.cholesky(_lhs(fl.stiff, h))
    du = col.cholesky_solve(factor, [h * v for v in ydot[:m]])
    y_new = [a + b for a, b in zip(y[:m], du)] + [a + h * v for a, v in zip(y[m:], ydot[m:])]
    at = evaluate(y_new)
    local = [0.5 * h * (a - b) for a, b in zip(at.ydot[:m], ydot[:m])]
    diff = col.cholesky_solve(factor, local)
    return y_new, at, _norm(spec, diff, y, y_new)


def equilibrium(spec, evaluate: Evaluate, y: list, fl: Flow, h: torch.Tensor):
    """The equilibrium mode's step: implicit Euler with h λ̇ <= λ, no error estimate."""
    m = spec.m
    ydot = fl.slope.ydot
    lam_dot = [torch.minimum(v, lam / h) for v, lam in zip(ydot[m:], y[m:])]
    y_new, at, _ = implicit_euler(spec, evaluate, y, fl, h, list(ydot[:m]) + lam_dot)
    return y_new, at, torch.zeros_like(h)


def explicit(spec, evaluate: Evaluate, y: list, fl: Flow, h: torch.Tensor):
    """An explicit Runge-Kutta method of a tableau (:class:`vanet.integrators.ExplicitRK`)."""
    tab = INTEGRATORS[spec.integrator].tableau  # type: ignore[attr-defined]
    a, b, e = tab.a, tab.b, tab.e
    ks = [fl.slope.ydot]
    for row in a:
        inc = _weighted(h, row, ks)
        ks.append(evaluate([add(v, d) for v, d in zip(y, inc)]).ydot)
    y_new = [add(v, d) for v, d in zip(y, _weighted(h, b, ks))]
    at = evaluate(y_new)
    if e is None:
        return y_new, at, torch.zeros_like(h)
    diff = _weighted(h, e, [*ks, at.ydot])
    return y_new, at, _norm(spec, diff[: spec.m], y, y_new)


class _Stages(NamedTuple):
    """A Rosenbrock-W method's stage coefficients in u_i = Σ_j γ_ij k_j (IV.7 (7.25))."""

    gamma: float
    a: list
    c: list
    m: list
    m_low: list


def _stages(method: type[RosenbrockW]) -> _Stages:
    """A = α Γ⁻¹, c = diag(1/γ) − Γ⁻¹, m = b Γ⁻¹, m̂ = b̂ Γ⁻¹ of ``method``'s coefficients."""
    inv = torch.linalg.inv(torch.tensor(method.gamma, dtype=torch.float64))
    return _Stages(
        method.gamma[0][0],
        (torch.tensor(method.alpha, dtype=torch.float64) @ inv).tolist(),
        (torch.diag(inv.diagonal()) - inv).tolist(),
        (torch.tensor(method.b, dtype=torch.float64) @ inv).tolist(),
        (torch.tensor(method.b_low, dtype=torch.float64) @ inv).tolist(),
    )


def rosenbrock(spec, evaluate: Evaluate, y: list, fl: Flow, h: torch.Tensor):
    """ROS34PW2: one factorisation, one solve and one evaluation per stage."""
    rw = _stages(INTEGRATORS[spec.integrator])  # type: ignore[arg-type]
    c, g = spec.m, rw.gamma
    hg = g * h
    factor = col.cholesky(_lhs(fl.stiff, hg))
    us: list[list] = []
    for i in range(len(rw.m)):
        slope = fl.slope.ydot
        if i:
            shift = [total([mul(a, u[k]) for a, u in zip(rw.a[i], us)]) for k in range(len(y))]
            slope = evaluate([add(v, d) for v, d in zip(y, shift)]).ydot
        rhs = [hg * v for v in slope]
        extra = [total([mul(cc, u[k]) for cc, u in zip(rw.c[i][:i], us) if cc != 0.0])
                 for k in range(len(y))]  # fmt: skip
        rhs = [add(r, mul(g, x)) for r, x in zip(rhs, extra)]
        du = col.cholesky_solve(factor, rhs[:c])
        us.append(du + rhs[c:])
    y_new = [add(v, total([mul(w, u[k]) for w, u in zip(rw.m, us) if w != 0.0]))
             for k, v in enumerate(y)]  # fmt: skip
    diff = [total([mul(w - wl, u[k]) for w, wl, u in zip(rw.m, rw.m_low, us) if w != wl])
            for k in range(c)]  # fmt: skip
    diff = col.cholesky_solve(factor, diff)
    return y_new, evaluate(y_new), _norm(spec, diff, y, y_new)


def attempt(spec: FlowSpec):
    """The attempt of the spec's step kind."""
    if spec.integrator == "equilibrium":
        return equilibrium
    method = INTEGRATORS[spec.integrator]
    if issubclass(method, ExplicitRK):
        return explicit
    if issubclass(method, RosenbrockW):
        return rosenbrock
    return implicit_euler


def resize(spec: FlowSpec, h: torch.Tensor, err: torch.Tensor, ok: torch.Tensor) -> torch.Tensor:
    """The next step size after a try (the integrator's ``resize``)."""
    if spec.integrator == "equilibrium":
        return torch.where(ok, spec.growth * h, h / spec.growth**2)
    order = INTEGRATORS[spec.integrator].order_low
    if order is None:
        return torch.where(ok, 1.5 * h, 0.5 * h)
    factor = (SAFETY * err.clamp_min(1e-10) ** (-1.0 / (order + 1))).clamp(SHRINK, GROW)
    factor = torch.where(~ok & (err <= 1.0), factor.clamp_max(0.5), factor)
    return h * factor
