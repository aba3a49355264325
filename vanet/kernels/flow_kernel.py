"""The generation kernel: K iterations of the generator's loop as one pure function of tensors.

One iteration is :meth:`vanet.generation.Generator`'s: the plan from each point, the flow at the
state, the record row, the verdict, and one try of a step, accepted where V (9) does not increase
(by the integrator's margin), the local error is within the path tolerance, the state is finite
and no λ^k decreases. :func:`build` returns the function for one :class:`FlowSpec`:

``chunk(y, s, h, steps, code, fresh, theta0, free, anchors, weights, floors)`` ->
``(y, s, h, steps, code, fresh, rows, recorded, moving)``

with the working set's W elements: y (W, m + n) the state (u, Λ), s and h (W,), steps and code
(W,) int64, fresh (W,) bool (the state is not recorded yet), θ(0) and free (W, m), the planners'
anchors and weights (W, n, l) and floors (W, n). ``rows`` (K, W, F) are the record rows of the K
iterations (:attr:`FlowSpec.row_width`, the fields of :data:`vanet.generation.FIELDS`), recorded
where ``recorded`` (K, W); ``moving`` (W,) the elements that tried a step in the last iteration
(none: every element has stopped and its last state is recorded).

An element that has stopped keeps its state (it tries steps of size 0, never accepted), so running
a chunk past the end changes nothing. The kinematics are computed at the state once per chunk and
carried from accepted steps. The whole function is elementwise over the batch: a compiler fuses it
into a few loops, and an element's numbers do not depend on the others.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import NamedTuple

import torch

from vanet.kernels import flow_columns as col
from vanet.kernels import flow_equations as eq
from vanet.kernels import flow_steps as steps_
from vanet.kernels.flow_equations import Flow
from vanet.kernels.flow_kinematics import kinematics, select
from vanet.kernels.flow_spec import FlowSpec


def verdict(spec: FlowSpec, fl: Flow, steps: torch.Tensor, h: torch.Tensor, s: torch.Tensor):
    """The status code each element would stop with now (-1: keep going), as the eager verdict.

    Later tests win: converged over stationary over a trap over the step limit.
    """
    conv_code, stat_code, trap_code, limit_code, _ = spec.codes
    tol, eta = spec.option("tol"), spec.option("eta")
    conv = None
    for err, optional in zip(fl.error, spec.optional):
        ok = (err <= tol) | optional if not optional else torch.ones_like(err, dtype=torch.bool)
        conv = ok if conv is None else conv & ok
    assert conv is not None
    zero = fl.delta <= spec.option("stationary_tol") * col.as_column(fl.slope.sum_e, s)
    eta_h, eta_s = (h, s) if eta == 1.0 else (eta * h, eta * s)
    stuck = (h > 0) & (eta_h < spec.option("min_step") * (1 + eta_s))
    rest = fl.at_rest | stuck
    code = torch.where(steps >= spec.option("max_steps"), limit_code, -1)
    code = torch.where(rest & fl.blocked, trap_code, code)
    code = torch.where((rest & ~fl.blocked) | zero, stat_code, code)
    return torch.where(conv, conv_code, code)


class _Fixed(NamedTuple):
    """The inputs a motion keeps: θ(0), free joints, the planners' anchors, weights and floors."""

    theta0: list
    free: list
    anchors: list
    weights: list
    floors: list


def _fixed(spec: FlowSpec, theta0, free, anchors, weights, floors) -> _Fixed:
    n, l = spec.n, spec.l
    return _Fixed(
        col.columns(theta0),
        col.columns(free),
        [[anchors[:, i, c] for c in range(anchors.shape[-1])] for i in range(n)],
        [[weights[:, i, c] for c in range(l)] for i in range(n)],
        col.columns(floors),
    )


def _iterate(spec: FlowSpec, fx: _Fixed, kin, ys, s, h, steps, code, fresh, last: bool):
    """One iteration (module docstring); ``last``: the chunk's last (its kinematics not kept).

    Returns:
        The new (kin, ys, s, h, steps, code, fresh), the record row (W, F) of the state it started
        from, and the elements that tried a step.
    """
    m = spec.m
    x = eq.points(spec, kin)
    pl = eq.plan(spec, kin, fx.anchors, fx.weights, fx.floors)
    fl = eq.flow(spec, ys[:m], ys[m:], kin, pl, fx.theta0, fx.free)
    assert isinstance(fl, Flow)
    sl = fl.slope
    row = [s, *sl.theta, *_flat(x), sl.V, *fl.E, *ys[m:], fl.A, fl.delta,
           *_flat(pl.targets), *_flat(pl.weights)]  # fmt: skip
    running = code == spec.codes[4]
    done = verdict(spec, fl, steps, h, s)
    code = torch.where(running & (done >= 0), done, code)
    act = running & (done < 0)
    speed = None
    for v in sl.ydot[:m]:
        speed = torch.abs(v) if speed is None else torch.maximum(speed, torch.abs(v))
    assert speed is not None
    h = torch.where(h > 0, h, spec.option("first_step") / torch.where(speed > 0, speed, 1.0))
    h_try = torch.where(act, h, 0.0)

    def evaluate(state):
        return eq.evaluate(spec, state, pl, fx.theta0, fx.free)

    y_new, at, err = steps_.attempt(spec)(spec, evaluate, ys, fl, h_try)
    err = torch.where(torch.isnan(err), torch.inf, err)
    change = [a - b for a, b in zip(y_new, ys)]
    bound = sl.V
    if spec.decrease:  # V must fall by that fraction of its predicted decrease
        model = col.add(col.dot(fl.grad, change[:m]), col.mul(sl.sum_e, change[m]))
        bound = bound + spec.decrease * model
    ok = act & (err <= 1.0) & torch.isfinite(at.V) & (at.V <= bound)
    for v in y_new:
        ok = ok & torch.isfinite(v)
    for v in change[m:]:
        ok = ok & (v >= 0)
    return (
        kin if last else select(ok, at.kin, kin),
        [torch.where(ok, a, b) for a, b in zip(y_new, ys)],
        torch.where(ok, s + h, s),
        torch.where(act, steps_.resize(spec, h, err, ok), h),
        steps + ok.to(steps.dtype),
        code,
        ok,
        col.stack(row, s),
        act,
    )


def build(spec: FlowSpec) -> Callable[..., tuple[torch.Tensor, ...]]:
    """The chunk function of ``spec``: :attr:`FlowSpec.chunk` iterations unrolled."""
    m = spec.m

    def chunk(y, s, h, steps, code, fresh, theta0, free, anchors, weights, floors):
        fx = _fixed(spec, theta0, free, anchors, weights, floors)
        ys = col.columns(y)
        kin = kinematics(spec, eq.output(spec, ys[:m]))
        rows, recorded, act = [], [], fresh
        for k in range(spec.chunk):
            recorded.append(fresh)
            kin, ys, s, h, steps, code, fresh, row, act = _iterate(
                spec, fx, kin, ys, s, h, steps, code, fresh, k == spec.chunk - 1
            )
            rows.append(row)
        return (
            torch.stack(ys, -1), s, h, steps, code, fresh, torch.stack(rows),
            torch.stack(recorded), act.sum(),
        )  # fmt: skip

    return chunk


def _flat(nested: list) -> list:
    """Row-major entries of an (n, l) list."""
    return [v for row in nested for v in row]
