"""The generation kernel: K iterations of the generator's loop as one pure function of tensors.

One iteration is :meth:`vanet.generation.Generator`'s: the plan from each point, the flow at the
state, the record row, the verdict (the generator's own pure verdict function, handed to
:func:`build`), and one try of a step, accepted where V (9) does not increase (by the
integrator's margin), the local error is within the path tolerance, the state is finite and no
λ^k decreases. :func:`build` returns the function for one :class:`FlowSpec`:

``chunk(y, s, h, steps, code, fresh, arrival, theta0, free, anchors, weights, floors)`` ->
``(y, s, h, steps, code, fresh, arrival, rows, moving)``

with the working set's W elements on the last axis of every tensor
(:data:`~vanet.kernels.flow_columns.BATCH_AXIS`): y (m + n, W) the state (u, Λ), s and h (W,),
steps and code (W,) int64, fresh (W,) bool (the state is not recorded yet), arrival (W,) (the
first s with every required point at its target, nan before), θ(0) and free (m, W), the
planners' anchors (n, :attr:`FlowSpec.anchor_width`, W), weights (n, l, W) and floors (n, W).
``rows`` (K, F + 1, W) are the record rows of the K iterations (the fields of
:data:`vanet.generation.FIELDS`, the points :attr:`FlowSpec.point_width` wide) and, last, 1 where
the row is recorded (the state is new), else 0 (one output, so a loop that must copy what it
keeps copies once a call); ``moving`` () the number of elements that tried a step in the last
iteration (0: every element has stopped and its last state is recorded).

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

#: The verdict: ``verdict(error, optional, delta, sum_e, at_rest, blocked, steps, h, s, **options)
#: -> (code, arrived)`` (:func:`vanet.generation.stop_rule.verdict`).
Verdict = Callable[..., tuple[torch.Tensor, torch.Tensor]]
#: The solver options the verdict takes (keyword arguments, from the spec's solver constants).
VERDICT_OPTIONS = ("stop", "tol", "stationary_tol", "min_step", "eta", "max_steps")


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
        [[anchors[i, c] for c in range(anchors.shape[1])] for i in range(n)],
        [[weights[i, c] for c in range(l)] for i in range(n)],
        col.columns(floors),
    )


def _iterate(
    spec: FlowSpec,
    judge: Verdict,
    fx: _Fixed,
    kin,
    ys,
    s,
    h,
    steps,
    code,
    fresh,
    arrival,
    last: bool,
):
    """One iteration (module docstring); ``last``: the chunk's last (its kinematics not kept).

    Returns:
        The new (kin, ys, s, h, steps, code, fresh, arrival), the record row (F + 1, W) of the
        state it started from (its last column: 1 where that state is new, to be recorded), and
        the elements that tried a step.
    """
    m = spec.m
    x = eq.points(spec, kin)
    pl = eq.plan(spec, kin, fx.anchors, fx.weights, fx.floors)
    fl = eq.flow(spec, ys[:m], ys[m:], kin, pl, fx.theta0, fx.free)
    assert isinstance(fl, Flow)
    sl = fl.slope
    row = [s, *sl.theta, *_flat(x), sl.V, *fl.E, *ys[m:], fl.A, fl.delta,
           *_flat(pl.targets), *_flat(pl.weights), fresh.to(s.dtype)]  # fmt: skip
    running = code == spec.codes[4]
    optional = torch.tensor(spec.optional, device=s.device)
    done, arrived = judge(
        torch.stack([col.as_column(e, s) for e in fl.error], -1), optional,
        col.as_column(fl.delta, s), col.as_column(sl.sum_e, s), fl.at_rest, fl.blocked, steps, h,
        s, **{k: spec.option(k) for k in VERDICT_OPTIONS},
    )  # fmt: skip
    arrival = torch.where(running & arrived & torch.isnan(arrival), s, arrival)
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
        arrival,
        col.stack(row, s),
        act,
    )


def build(spec: FlowSpec, judge: Verdict) -> Callable[..., tuple[torch.Tensor, ...]]:
    """The chunk function of ``spec`` (:attr:`FlowSpec.chunk` iterations) with the verdict ``judge``."""
    m = spec.m

    def chunk(y, s, h, steps, code, fresh, arrival, theta0, free, anchors, weights, floors):
        fx = _fixed(spec, theta0, free, anchors, weights, floors)
        ys = col.columns(y)
        kin = kinematics(spec, eq.output(spec, ys[:m]))
        rows, act = [], fresh
        for k in range(spec.chunk):
            kin, ys, s, h, steps, code, fresh, arrival, row, act = _iterate(
                spec, judge, fx, kin, ys, s, h, steps, code, fresh, arrival, k == spec.chunk - 1
            )
            rows.append(row)
        return (
            torch.stack(ys), s, h, steps, code, fresh, arrival, torch.stack(rows), act.sum(),
        )  # fmt: skip

    return chunk


def _flat(nested: list) -> list:
    """Row-major entries of an (n, l) list."""
    return [v for row in nested for v in row]
