"""Many variants of one figure's config in one batch: scene families and sweeps of a free setting.

A family of 100 random scenes, or a sweep of γ_max, run one by one would cost 100 runs; the closed
loop and the generator are batched, and a batch of 100 costs about twice one run (their steps are
dominated by per-operation overhead, not by arithmetic). Each variant is an ordinary config (it
could be run alone with ``vanet generate``/``vanet control``); what may vary within one batch:

* generation: θ(0), the goal of the goal planners, the obstacles (one circle set per scene);
* control: θ(0), every subsystem's target, the scale of its weights W^i, and μ's law (γ_max, q(0),
  α); the arm, the points, B^i, the potential and the integrator are the first variant's.

Control variants share one adaptive step (the integrator's error norm is over the whole batch): its
tolerances are divided by √B, so that no element's error can exceed what the single run allows.
Each element stops at its own rest (the config's criterion) and the batch at the last one or at
``t_final``.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Sequence
from typing import Any

import torch

from vanet.control import Multiplier, Status
from vanet.errors import VanetError
from vanet.reproduce.runs import Motion, control_motion, generation_motion


def run_generation_batch(cfgs: Sequence[Any]) -> list[Motion]:
    """Generate every variant of one generation config at once; one :class:`Motion` each."""
    from vanet.avoidance import CircleBatch, Sensor
    from vanet.planning import PotentialFieldPlanner
    from vanet.runs.generate import build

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


class _Scenes:
    """Each batch element's own targets and weight scales on one controller, exact to rounding.

    Element b's subsystem i has target X*_bi and weights s_bi W^i (W^i the first variant's). Its
    point is mapped to x' = X*_i − √s_bi (X*_bi − x) and its Jacobian to J' = √s_bi J, so that the
    controller's error X*_i − x' = √s_bi (X*_bi − x) gives δ^i = J'ᵀ W^i e' = Jᵀ (s_bi W^i)(X*_bi − x)
    (33) and E^i = ½ s_bi |X*_bi − x|²_W (36): the element's own.

    Args:
        kinematics: The subsystems' virtual arms.
        targets: (B, n, l) each element's targets [m].
        reference: (n, l) the controller's targets [m].
        scale: (B, n) each element's weight scale s_bi > 0.
    """

    def __init__(self, kinematics, targets, reference, scale):
        self.kinematics = kinematics
        self.targets, self.reference = targets, reference
        self.root = scale.sqrt()[..., None]  # (B, n, 1)

    def __call__(self, theta: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        """``(B, m) -> ((B, n, l), (B, n, l, m))``, mapped."""
        x, jac = self.kinematics(theta)
        return self.reference - self.root * (self.targets - x), self.root[..., None] * jac

    def unmap(self, mapped: torch.Tensor) -> torch.Tensor:
        """The true points (T, B, n, l) of mapped ones."""
        return self.targets - (self.reference - mapped) / self.root


@dataclasses.dataclass(frozen=True)
class _Element:
    """One element's sampled run, with the fields :func:`control_motion` reads."""

    t: torch.Tensor
    theta: torch.Tensor
    dtheta: torch.Tensor
    points: torch.Tensor
    joints: torch.Tensor
    targets: torch.Tensor
    H: torch.Tensor
    displacement: torch.Tensor
    manipulability: torch.Tensor
    status: str
    steps: int


def run_control_batch(cfgs: Sequence[Any], kinematics=None) -> list[Motion]:
    """Simulate every variant of one control config at once; one :class:`Motion` each.

    Args:
        cfgs: The variants (see the module's docstring for what may differ).
        kinematics: The subsystems' virtual arms (default: the config's).
    """
    from vanet.control import Controller
    from vanet.integrators import EmbeddedRK
    from vanet.potentials import joint_displacement, manipulability
    from vanet.runs.control import build_controller

    built = [build_controller(c) for c in cfgs]
    ctl, _ = built[0]
    subs = ctl.subsystems
    for c, (other, _) in zip(cfgs, built):
        if not torch.equal(other.subsystems.damping, subs.damping):
            raise VanetError(f"{c.name}: a batch needs the same B^i in every variant")
    if cfgs[0].control.potential.name != "constant" and len({c.theta0 for c in cfgs}) > 1:
        raise VanetError("a batch with a θ(0)-dependent potential needs one θ(0)")
    targets = torch.stack([o.subsystems.targets for o, _ in built])  # (B, n, l)
    ratio = torch.stack([o.subsystems.weights / subs.weights for o, _ in built])  # (B, n, l)
    if not torch.allclose(ratio, ratio[..., :1].expand_as(ratio), rtol=1e-12, atol=0):
        raise VanetError("a batch scales each subsystem's weights by one factor")
    scenes = _Scenes(
        kinematics or subs.kinematics, targets, subs.targets, ratio[..., 0].contiguous()
    )
    mult = [c.control.multiplier for c in cfgs]
    multiplier = Multiplier(  # (B,) γ_max and α, one per run
        torch.tensor([m.gamma_max for m in mult], dtype=torch.float64),
        torch.tensor([m.alpha for m in mult], dtype=torch.float64),
        mult[0].scaled,
    )
    controller = Controller(
        ctl.dynamics, dataclasses.replace(subs, kinematics=scenes), ctl.potential, multiplier
    )
    theta0 = torch.stack([th for _, th in built])
    q0 = torch.tensor([m.q0 for m in mult], dtype=torch.float64)
    settings = cfgs[0].control
    integrator = settings.integrator.build()
    if isinstance(integrator, EmbeddedRK):
        root = math.sqrt(len(cfgs))
        integrator = type(integrator)(integrator.dt, integrator.rtol / root, integrator.atol / root)
    run = _settle(controller, theta0, q0, integrator, settings)
    arm = ctl.dynamics.arm
    m = arm.n_joints
    points = scenes.unmap(run.points)  # (T, B, n, l)
    out = []
    for b, c in enumerate(cfgs):
        end = int(run.end[b]) + 1
        theta = run.y[:end, b, :m]
        element = _Element(
            t=run.t[:end],
            theta=theta,
            dtheta=run.y[:end, b, m : 2 * m],
            points=points[:end, b],
            joints=arm.joint_positions(theta),
            targets=targets[b],
            H=run.energy[:end, b],
            displacement=joint_displacement(theta, theta0[b]),
            manipulability=manipulability(arm, theta),
            status=str(_status(bool(run.rest[b]), points[end - 1, b, -1], targets[b][-1], c)),
            steps=int(run.steps[b]),
        )
        out.append(control_motion(c, element))
    return out


def _status(rest: bool, point: torch.Tensor, target: torch.Tensor, cfg: Any) -> Status:
    """The run's :class:`~vanet.control.Status`, by the rule of :func:`vanet.control.simulate`.

    At rest within ``control.goal_tolerance`` [m] of the last subsystem's target, at rest
    elsewhere, or stopped by the time cap.
    """
    if not rest:
        return Status.TIME_CAP
    near = float(torch.linalg.vector_norm(point - target)) < cfg.control.goal_tolerance
    return Status.AT_GOAL if near else Status.AT_REST_ELSEWHERE


@dataclasses.dataclass(frozen=True)
class _Run:
    """A batch's samples (T of them) and where each element ended."""

    t: torch.Tensor  # (T,)
    y: torch.Tensor  # (T, B, 2m + 2)
    points: torch.Tensor  # (T, B, n, l), mapped
    energy: torch.Tensor  # (T, B)
    end: torch.Tensor  # (B,) the sample at which each element came to rest, or the last
    rest: torch.Tensor  # (B,) whether it came to rest
    steps: torch.Tensor  # (B,) steps taken until then


def _settle(controller, theta0, q0, integrator, settings) -> _Run:
    """Integrate the batch from rest until every element is at rest or ``t_final``.

    The loop of :func:`vanet.control.simulate` (samples every ``record_dt`` at the end of the first
    step at or past it, rest checked at every sample, only the last step cut), for B elements.
    """
    b, m = theta0.shape
    y = torch.cat((theta0, torch.zeros_like(theta0), q0[:, None], q0.new_zeros(b, 1)), dim=-1)
    t, dt, steps = 0.0, integrator.dt, 0
    times, ys, points, energy = [], [], [], []
    end = torch.full((b,), -1, dtype=torch.long)
    taken = torch.zeros(b, dtype=torch.long)
    t_final, record_dt = settings.t_final, settings.record_dt
    with torch.inference_mode():
        while True:
            state = controller.evaluate(*controller.split(y))
            times.append(t)
            ys.append(y)
            points.append(state.points)
            energy.append(state.energy)
            if not bool(torch.isfinite(y).all()):
                raise VanetError(f"the simulation diverged at t = {t:.6g} s")
            speed = y[:, m : 2 * m].abs().amax(-1)
            drive = torch.linalg.vector_norm(state.delta, dim=-1)
            now = (end < 0) & (speed < settings.rest_velocity) & (drive < settings.rest_delta)
            end[now], taken[now] = len(times) - 1, steps
            if bool((end >= 0).all()) or t >= t_final * (1 - 1e-12):
                break
            t_sample = min(record_dt * (math.floor(t / record_dt + 1e-9) + 1), t_final)
            while t < t_sample * (1 - 1e-12):
                step = integrator.step(controller.rhs, t, y, min(dt, t_final - t))
                y, t, steps, dt = step.y, t + step.dt, steps + 1, step.dt_next
    rest = end >= 0
    taken[~rest] = steps
    end[~rest] = len(times) - 1
    return _Run(
        torch.tensor(times, dtype=torch.float64),
        torch.stack(ys),
        torch.stack(points),
        torch.stack(energy),
        end,
        rest,
        taken,
    )
