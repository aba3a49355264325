r"""Trajectory generation in one call: an arm, its subsystems' points and planners, θ(0).

:func:`generate` is what ``vanet generate`` does, from Python::

    arm = vanet.PlanarArm.uniform(5, 0.4)
    traj = vanet.generate(arm, [vanet.VirtualPoint(5)], [vanet.GoalPlanner((-0.2, 0.6))],
                          theta0=[0.3] * 5, solver=vanet.SolverConfig(lambda0=10.0))

(Fig. 8(a)). The subsystems' networks are the arm's exact kinematics unless a trained network is
given (the paper's choice for generation, Sec. III-C.2: "to avoid computational error"); on pose
coordinates (a spatial arm with orientation, l = 6) the subsystems see the pose error
(:class:`~vanet.generation.pose.PoseGroup`). A batch of goals replaces the goal of every planner
that has one, one motion per goal, each from θ(0). :func:`compose` builds the
:class:`~vanet.generation.generator.Generator` without running it.
"""

from __future__ import annotations

import copy
import math
from collections.abc import Mapping, Sequence
from typing import Any

import torch

from vanet.arms.virtual import VirtualPoint
from vanet.errors import ParameterError
from vanet.generation.exchange import Exchange
from vanet.generation.generator import DEFAULT, Generator
from vanet.generation.pose import PoseGroup
from vanet.generation.solver import SolverConfig
from vanet.generation.subsystems import SubsystemGroup
from vanet.generation.trajectory import Trajectory
from vanet.networks.base import KinematicsNetwork
from vanet.networks.exact import ExactNetwork
from vanet.planning.base_planner import POSE_DIM, Planner


def _holding(network: KinematicsNetwork, arm: Any, points: Sequence[VirtualPoint]):
    """``network`` holding exactly ``points``, in that order (a selection of its subsystems)."""
    if (network.n_joints, network.task_dim) != (arm.n_joints, arm.task_dim):
        raise ParameterError(
            f"network: holds a network of a {network.n_joints}-joint arm with l = "
            f"{network.task_dim}, not of this {arm.n_joints}-joint arm with l = {arm.task_dim}"
        )
    if network.points == tuple(points):
        return network
    missing = [p.label(arm.n_joints) for p in points if p not in network.points]
    if missing:
        raise ParameterError(f"network: holds no subsystem for {', '.join(missing)}")
    return network.select([network.points.index(p) for p in points])


def compose(
    arm: Any,
    points: Sequence[VirtualPoint],
    planners: Sequence[Planner],
    *,
    network: KinematicsNetwork | None = None,
    solver: SolverConfig = DEFAULT,
    fixed: Sequence[int] = (),
    failures: Mapping[int, float] | None = None,
    exchange: Exchange | None = None,
) -> Generator:
    """The generator of the subsystems at ``points`` with their ``planners`` on ``arm``.

    Args:
        arm: The actual arm (:class:`~vanet.arms.PlanarArm` or ``ChainArm``).
        points: The virtual end-points, one subsystem each.
        planners: One planner per point, in the same order.
        network: The subsystems' network (a trained one holding every point, e.g. from
            :func:`vanet.load_network`; it is frozen: no gradients to its weights, eval mode);
            None: the arm's exact kinematics. Pose coordinates take none (their subsystems use
            the exact kinematics).
        solver: Integration and stopping options.
        fixed: Joints (numbered from 1, as in the paper) clamped by (26).
        failures: Joints (from 1) that fail during the motion -> the time variable s at which
            they fail; (26) clamps them from then on.
        exchange: How the holders' sums are added (default: in-process).

    Raises:
        ParameterError: A bad argument (the error names it).
    """
    points = tuple(points)
    planners = tuple(planners)
    m = arm.n_joints
    if not points:
        raise ParameterError("points: give at least one virtual end-point (one per subsystem)")
    if len(planners) != len(points):
        raise ParameterError(
            f"planners: one planner per point: {len(points)} points, {len(planners)} planners"
        )
    for k, planner in enumerate(planners):
        if not isinstance(planner, Planner):
            raise ParameterError(f"planners: [{k}] is not a planner, got {planner!r}")
    if not isinstance(solver, SolverConfig):
        raise ParameterError(f"solver: expected a SolverConfig, got {solver!r}")
    try:
        solver.check()
    except ValueError as exc:  # the record's own "<field>: <reason>"
        raise ParameterError(f"solver: {exc}") from exc
    mask = torch.zeros(m, dtype=torch.bool)
    for j in fixed:
        if isinstance(j, bool) or not isinstance(j, int) or not 1 <= j <= m:
            raise ParameterError(f"fixed: joint {j!r} is not one of 1..{m}")
        mask[j - 1] = True
    at = torch.full((m,), torch.inf, dtype=torch.float64)
    for j, s in (failures or {}).items():
        if isinstance(j, bool) or not isinstance(j, int) or not 1 <= j <= m:
            raise ParameterError(f"failures: joint {j!r} is not one of 1..{m}")
        if not (math.isfinite(s) and s >= 0):
            raise ParameterError(f"failures: joint {j} fails at s = {s}: must be finite and >= 0")
        at[j - 1] = s
    group: SubsystemGroup
    if arm.task_dim == POSE_DIM:  # pose coordinates: the flow sees the pose error
        if network is not None:
            raise ParameterError(
                "network: pose coordinates (l = 6) use the arm's exact kinematics: give none"
            )
        group = PoseGroup(arm, points, planners)
    else:
        net = ExactNetwork(arm, points) if network is None else _holding(network, arm, points)
        group = SubsystemGroup(net, planners)
    return Generator([group], arm.limits().to(torch.float64), solver, mask, exchange, at)


def generate(
    arm: Any,
    points: Sequence[VirtualPoint],
    planners: Sequence[Planner],
    theta0: Any,
    *,
    goals: Any = None,
    network: KinematicsNetwork | None = None,
    solver: SolverConfig = DEFAULT,
    fixed: Sequence[int] = (),
    failures: Mapping[int, float] | None = None,
    progress: bool = False,
) -> Trajectory:
    """Drive the subsystems from θ(0) to an equilibrium: the motion of each batch element.

    Args:
        arm: The actual arm.
        points: The virtual end-points, one subsystem each.
        planners: One planner per point (:class:`~vanet.planning.GoalPlanner`, ...).
        theta0: (m,) or (B, m) initial postures [rad], within the joint limits (a list is read as
            float64; a tensor keeps its dtype).
        goals: (B, l) a batch of goals: each replaces the goal of every planner that has one
            (one motion per goal, each from θ(0)); None: the planners' own goals.
        network: The subsystems' network (None: the arm's exact kinematics); see :func:`compose`.
        solver: Integration and stopping options.
        fixed: Joints (from 1) clamped by (26).
        failures: Joints (from 1) that fail during the motion -> the s at which they fail.
        progress: Show a progress bar on stderr.

    Returns:
        The :class:`~vanet.generation.trajectory.Trajectory` (B elements), a status each.

    Raises:
        ParameterError: A bad argument (the error names it).
        ArmError: θ(0) outside (or exactly at) a joint's limits.
    """
    m = arm.n_joints
    theta = (
        theta0 if isinstance(theta0, torch.Tensor) else torch.tensor(theta0, dtype=torch.float64)
    )
    if theta.ndim not in (1, 2) or theta.shape[-1] != m or not bool(torch.isfinite(theta).all()):
        raise ParameterError(
            f"theta0: expected (m,) or (B, m) finite angles with m = {m}, got shape {tuple(theta.shape)}"
        )
    theta = theta.reshape(-1, m)
    planners = tuple(planners)
    if goals is not None:
        batch = (
            goals if isinstance(goals, torch.Tensor) else torch.tensor(goals, dtype=torch.float64)
        )
        if (
            batch.ndim != 2
            or batch.shape[-1] != arm.task_dim
            or not bool(torch.isfinite(batch).all())
        ):
            raise ParameterError(
                f"goals: expected (B, {arm.task_dim}) finite goals, got shape {tuple(batch.shape)}"
            )
        if not any(p.has_goal for p in planners):
            raise ParameterError("goals: no planner has a goal to replace")
        planners = tuple(_retargeted(p, batch) if p.has_goal else p for p in planners)
        if theta.shape[0] not in (1, batch.shape[0]):
            raise ParameterError(
                f"theta0: {theta.shape[0]} postures for {batch.shape[0]} goals (give 1 or B)"
            )
        theta = theta.expand(batch.shape[0], m)
    gen = compose(
        arm, points, planners, network=network, solver=solver, fixed=fixed, failures=failures
    )
    return gen.run(theta, progress=progress)


def _retargeted(planner: Planner, goals: torch.Tensor) -> Planner:
    """A copy of ``planner`` with one goal per batch element (the caller's planner is left be)."""
    twin = copy.copy(planner)
    twin.retarget(goals)
    return twin


__all__ = ["compose", "generate"]
