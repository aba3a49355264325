r"""Pose goals of one point, with one retry from the same θ(0) at a stronger pull.

:func:`solve_poses` drives one point (the flange by default) of a spatial
:class:`~vanet.arms.chain.ChainArm` with pose coordinates to a batch of pose goals with the
generation flow (a :class:`~vanet.pose.PoseGroup`, the pose error (7)), and then, by default,
**retries once** every goal the first motion left outside the success tolerance:

- from the **same θ(0)** (every answer's motion starts at the robot's posture; nothing is
  restarted from another posture),
- with the orientation weights **and** λ(0) multiplied by :attr:`PoseRetry.factor` (default 3:
  the lever w_R / w_p from 0.1 m to 0.3 m, λ(0) from 100 to 300),
- keeping, per goal, **the better of the two answers** by the success measure
  q = max(|p* − p| / position_tol, angle(R, R*) / angle_tol) (success: q <= 1); the first answer
  is kept on a tie.

Why these two: on the iiwa14 at w_R / w_p = 0.1 m, 21 of the 23 goals of 1024 that a first
motion misses end with the flange within 0.1 mm of its position and 1–88° from its orientation
(``docs/spatial.md``): a system trap at a joint limit (``local_minimum``) or a penalty equilibrium
of V (9) (``stationary``), where the goal's pull λ w |Jᵀê| balances the posture term |θ(0) − θ|
(the Tikhonov point of ``docs/generation.md`` §3, whose bias falls as 1/λ). The retry strengthens
both what the failures lack: the orientation's share of the pull (w_R) and the pull against the
posture term (λ(0)); the stronger orientation weight also takes another path from the same θ(0),
past the limits that trapped the first. The rule was chosen on 4 seeds of 1024 goals and then
checked on 4 fresh ones (``docs/spatial.md``).

The floor of the inverse-distance schedule (:class:`~vanet.planning.PosePlanner`'s
``min_distance``) is by default a tenth of the goal tolerance (``solver.tol`` / 10): within it W
stays w / floor and the pull falls linearly. A floor far below the tolerance (1e-5 m) makes the
position part stiff once it has converged (W = 1e5 N/m while the orientation still turns), and
the flow creeps there with steps of 1e-4 to 1e-12; on 128 of the benchmark's goals the floor
1e-4 m took the same goals in a quarter of the CPU time (longest motion 471 steps, not 1086).
"""

from __future__ import annotations

import dataclasses
import math

import torch

from vanet import rotations
from vanet.errors import ConfigError
from vanet.generation import Generator, SolverConfig, Status
from vanet.generation.trajectory import Trajectory
from vanet.planning import PosePlanner
from vanet.pose import PoseGroup, pose_distance
from vanet.virtual import VirtualPoint

#: The solver of :func:`solve_poses`: λ(0) = 100 (the iiwa's position goals need it,
#: ``docs/spatial.md``) and the goal tolerance 1e-3 on the pose error (1 mm and 0.057°).
POSE_SOLVER = SolverConfig(lambda0=100.0, tol=1e-3)


@dataclasses.dataclass(frozen=True)
class PoseRetry:
    """The retry of :func:`solve_poses` and the success measure that decides it.

    Attributes:
        factor: The retry's orientation weights and λ(0) are the first run's times ``factor``
            (> 1).
        position_tol: Success: the point within this distance [m] of its goal position.
        angle_tol: Success: and within this angle [rad] of its goal orientation.
    """

    factor: float = 3.0
    position_tol: float = 1e-3
    angle_tol: float = math.radians(1.0)

    def check(self) -> None:
        """A factor > 1 and positive tolerances (finite)."""
        if not (math.isfinite(self.factor) and self.factor > 1):
            raise ValueError(f"factor: must be finite and > 1, got {self.factor}")
        for name in ("position_tol", "angle_tol"):
            v = getattr(self, name)
            if not (math.isfinite(v) and v > 0):
                raise ValueError(f"{name}: must be finite and > 0, got {v}")

    def measure(self, distance: torch.Tensor, angle: torch.Tensor) -> torch.Tensor:
        """The success measure q = max(distance / position_tol, angle / angle_tol), (B,)."""
        return torch.maximum(distance / self.position_tol, angle / self.angle_tol)


#: The default retry.
RETRY = PoseRetry()


@dataclasses.dataclass(frozen=True, eq=False)
class PoseSolution:
    """The answers of :func:`solve_poses` for B goals.

    Attributes:
        theta: (B, m) the final postures [rad] of the kept answers.
        trajectory: The kept answers' motions (each from θ(0)), one element per goal.
        first: The first motion of every goal.
        retry: The retry's motions of the goals in ``retried`` (in that order), or None.
        retried: (B,) the goals that were retried (first answer outside the tolerance).
        kept: (B,) the goals whose retry answer was kept (better by the measure).
        distance: (B,) the kept answers' position error [m].
        angle: (B,) and orientation error [rad].
        success: (B,) within ``position_tol`` and ``angle_tol``.
    """

    theta: torch.Tensor
    trajectory: Trajectory
    first: Trajectory
    retry: Trajectory | None
    retried: torch.Tensor
    kept: torch.Tensor
    distance: torch.Tensor
    angle: torch.Tensor
    success: torch.Tensor

    @property
    def status(self) -> tuple[Status, ...]:
        """The solver's status of each kept answer."""
        return self.trajectory.status


def _motion(arm, point, goals, theta0, weight, solver, min_distance) -> Trajectory:
    planner = PosePlanner(goals, weight=weight, min_distance=min_distance)
    gen = Generator([PoseGroup(arm, [point], [planner])], arm.limits(), solver)
    return gen.run(theta0.expand(goals.shape[0], -1))


def _times(lambda0: float | tuple[float, ...], factor: float) -> float | tuple[float, ...]:
    """λ(0) (one value or one per subsystem) times ``factor``."""
    if isinstance(lambda0, tuple):
        return tuple(v * factor for v in lambda0)
    return lambda0 * factor


def _errors(traj: Trajectory, goals: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
    return pose_distance(traj.final("points")[:, 0], goals)


def solve_poses(
    arm,
    goals: torch.Tensor,
    theta0: torch.Tensor,
    point: VirtualPoint | None = None,
    weight: tuple[float, float] = (1.0, 0.1),
    solver: SolverConfig = POSE_SOLVER,
    retry: PoseRetry | None = RETRY,
    min_distance: float | None = None,
) -> PoseSolution:
    """Drive ``point`` to each pose goal from θ(0); retry the misses once (module docstring).

    Args:
        arm: A spatial ChainArm with pose coordinates (``orientation=True``, l = 6).
        goals: (B, 6) pose goals (p* [m], φ* = log R* [rad]) in the base frame.
        theta0: (m,) or (B, m) θ(0) [rad], within the limits: every motion starts there.
        point: The controlled point (default: the end-effector, ``VirtualPoint(m)``).
        weight: (w_p [N/m], w_R [N·m/rad]) of the first run (the inverse-distance schedule).
        solver: The generation options (default :data:`POSE_SOLVER`).
        retry: The retry and the success measure; None: no retry (the first answers).
        min_distance: Floor [m, rad] of the inverse-distance schedule; default a tenth of the
            goal tolerance ``solver.tol`` (below it the pull falls linearly: see the module
            docstring).

    Returns:
        The :class:`PoseSolution`.

    Raises:
        ConfigError: A bad ``retry`` (one line naming the field).
        ArmError: An arm without pose coordinates, or θ(0) outside the limits.
    """
    measure = retry or PoseRetry()
    try:
        measure.check()
    except ValueError as exc:
        raise ConfigError(f"retry.{exc}") from exc
    point = VirtualPoint(arm.n_joints) if point is None else point
    min_distance = solver.tol / 10 if min_distance is None else min_distance
    goals = goals.reshape(-1, 6)
    theta0 = theta0.to(goals).expand(goals.shape[0], -1)
    first = _motion(arm, point, goals, theta0, weight, solver, min_distance)
    dist, ang = _errors(first, goals)
    q = measure.measure(dist, ang)
    retried = q > 1
    kept = torch.zeros_like(retried)
    second = None
    if retry is not None and bool(retried.any()):
        idx = retried.nonzero()[:, 0]
        stronger = (weight[0], weight[1] * retry.factor)
        pull = dataclasses.replace(solver, lambda0=_times(solver.lambda0, retry.factor))
        second = _motion(arm, point, goals[idx], theta0[idx], stronger, pull, min_distance)
        d2, a2 = _errors(second, goals[idx])
        better = measure.measure(d2, a2) < q[idx]
        kept[idx[better]] = True
        dist[idx[better]], ang[idx[better]] = d2[better], a2[better]
    else:
        retried = torch.zeros_like(retried)
    parts, slot = [], torch.cumsum(retried.long(), 0) - 1
    for b in range(goals.shape[0]):
        parts.append(second.element(int(slot[b])) if kept[b] and second else first.element(b))
    traj = Trajectory.cat(parts)
    return PoseSolution(
        theta=traj.final("theta"),
        trajectory=traj,
        first=first,
        retry=second,
        retried=retried,
        kept=kept,
        distance=dist,
        angle=ang,
        success=measure.measure(dist, ang) <= 1,
    )


def pose_goals(position: torch.Tensor, rotation: torch.Tensor) -> torch.Tensor:
    """Pose goals (..., 6) = (p, log R) from positions (..., 3) [m] and rotations (..., 3, 3)."""
    return torch.cat((position, rotations.log(rotation)), -1)


__all__ = ["POSE_SOLVER", "PoseRetry", "PoseSolution", "pose_goals", "solve_poses"]
