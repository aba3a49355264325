"""Many variants of one figure's config in one batch: scene families and sweeps of a free setting.

A family of 100 random scenes, or a sweep of γ_max, run one by one would cost 100 runs; the closed
loop and the generator are batched, and a batch of 100 costs about twice one run (their steps are
dominated by per-operation overhead, not by arithmetic). Each variant is an ordinary config (it
could be run alone with ``vanet generate``/``vanet control``); what may vary within one batch:

* generation: θ(0), the goal of the goal planners, the obstacles (one circle set per scene);
* control: what :func:`vanet.app.recipes.control_recipe.build_batch` lets differ (θ(0), targets, weights, damping
  and μ's law); the arm, the points, the potential's kind and the integrator are shared.

Each control element has its own time, step size and error test (:func:`vanet.control.simulate_batch`),
so it takes exactly the steps it takes alone, and stops at its own rest (the config's criterion)
or at ``t_final``.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Sequence
from typing import Any

import torch

from vanet.app.reproduce.figure_runs import Motion, control_motion, generation_motion
from vanet.errors import VanetError


def run_generation_batch(cfgs: Sequence[Any]) -> list[Motion]:
    """Generate every variant of one generation config at once; one :class:`Motion` each."""
    from vanet.app.recipes.generate_recipe import build
    from vanet.planning.field import CircleBatch, Sensor
    from vanet.planning.field_planner import PotentialFieldPlanner

    first = cfgs[0]
    goals = [_goal(c) for c in cfgs]
    gen_cfg = first.generation
    if goals[0] is not None:
        gen_cfg = dataclasses.replace(gen_cfg, goals=tuple(goals))
    gen, _ = build(dataclasses.replace(first, generation=gen_cfg))
    obstacles = [tuple(c.generation.obstacles) for c in cfgs]
    if obstacles[0]:
        circles = [
            CircleBatch(
                torch.tensor([obs[k].center for obs in obstacles], dtype=torch.float64),
                torch.tensor([obs[k].radius for obs in obstacles], dtype=torch.float64),
            )
            for k in range(len(obstacles[0]))
        ]
        for group in gen.groups:
            for planner in group.planners:
                if isinstance(planner, PotentialFieldPlanner):
                    planner.sensor = Sensor(circles)
    theta0 = torch.stack([c.initial_posture() for c in cfgs])
    traj = gen.run(theta0)
    return [generation_motion(c, traj.element(b)) for b, c in enumerate(cfgs)]


def _goal(cfg) -> tuple[float, ...] | None:
    """The goal of a generation config's goal planners (one goal for all of them), or None."""
    goals = {pc.goal for pc in cfg.generation.planners if pc.goal is not None}
    if len(goals) > 1:
        raise VanetError("a batch needs one goal for all goal planners of a variant")
    return next(iter(goals), None)


def run_control_batch(cfgs: Sequence[Any]) -> list[Motion]:
    """Simulate every variant of one control config at once; one :class:`Motion` each.

    The batch is :func:`vanet.app.recipes.control_recipe.run_batch`'s: every element takes the steps it would
    take alone (:func:`vanet.control.simulate_batch`).
    """
    from vanet.app.recipes.control_recipe import run_batch

    batch = run_batch(list(cfgs))
    return [control_motion(c, batch.element(b)) for b, c in enumerate(cfgs)]
