r"""Pose goals of one point, with one retry from the same θ(0) at a stronger pull.

:func:`solve_poses` drives one point (the flange by default) of a spatial
:class:`~vanet.arms.chain.ChainArm` with pose coordinates to a batch of pose goals with the
generation flow (a :class:`~vanet.generation.pose.PoseGroup`, the pose error (7)), and then, by default,
**retries once** every goal the first motion left outside the success tolerance:

- from the **same θ(0)** (every answer's motion starts at the robot's posture; nothing is
  restarted from another posture),
- with the orientation weights **and** λ(0) multiplied by :attr:`PoseRetry.factor` (default 3:
  the lever w_R / w_p from 0.1 m to 0.3 m, λ(0) from 100 to 300),
- keeping, per goal, **the better of the two answers** by the success measure
  q = max(|p* − p| / position_tol, angle(R, R*) / angle_tol) (success: q <= 1); the first answer
  is kept on a tie.

The rule is :func:`retry_misses`, for any batch of motions on pose coordinates (q: the largest
over the run's required points); ``vanet generate`` uses it with ``generation.retry``
(:mod:`vanet.app.recipes.generate_recipe`), :func:`solve_poses` for its one point.

Why these two: on the iiwa14 at w_R / w_p = 0.1 m, 21 of the 23 goals of 1024 that a first
motion misses end with the flange within 0.1 mm of its position and 1–88° from its orientation
(``docs/spatial.md``): a system trap at a joint limit (``local_minimum``) or a penalty equilibrium
of V (9) (``stationary``), where the goal's pull λ w |Jᵀê| balances the posture term |θ(0) − θ|
(the Tikhonov point of ``docs/generation.md`` §3, whose bias falls as 1/λ). The retry strengthens
both what the failures lack: the orientation's share of the pull (w_R) and the pull against the
posture term (λ(0)); the stronger orientation weight also takes another path from the same θ(0),
past the limits that trapped the first. The rule was chosen on 4 seeds of 1024 goals and then
checked on 4 fresh ones (``docs/spatial.md``).

The floor of the inverse-distance schedule (:class:`~vanet.planning.pose_planner.PosePlanner`'s
``min_distance``) is by default a tenth of the goal tolerance (``solver.tol`` / 10): within it W
stays w / floor and the pull falls linearly. A floor far below the tolerance (1e-5 m) makes the
position part stiff once it has converged (W = 1e5 N/m while the orientation still turns), and
the flow creeps there with steps of 1e-4 to 1e-12; on 128 of the benchmark's goals the floor
1e-4 m took the same goals in a quarter of the CPU time (longest motion 471 steps, not 1086).
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Callable, Sequence

import torch

from vanet.arms import rotations
from vanet.arms.virtual import VirtualPoint
from vanet.errors import ConfigError, ParameterError
from vanet.generation import Generator, SolverConfig, Status
from vanet.generation.pose import PoseGroup, pose_distance
from vanet.generation.trajectory import Trajectory
from vanet.planning.pose_planner import PosePlanner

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
            raise ParameterError(f"factor: must be finite and > 1, got {self.factor}")
        for name in ("position_tol", "angle_tol"):
            v = getattr(self, name)
            if not (math.isfinite(v) and v > 0):
                raise ParameterError(f"{name}: must be finite and > 0, got {v}")

    def measure(self, distance: torch.Tensor, angle: torch.Tensor) -> torch.Tensor:
        """The success measure q = max(distance / position_tol, angle / angle_tol), (B,)."""
        return torch.maximum(distance / self.position_tol, angle / self.angle_tol)


#: The default retry.
RETRY = PoseRetry()


def stronger_pull(solver: SolverConfig, factor: float) -> SolverConfig:
    """``solver`` with λ(0) (one value or one per subsystem) times ``factor`` (the retry's rule)."""
    lam = solver.lambda0
    lam = tuple(v * factor for v in lam) if isinstance(lam, tuple) else lam * factor
    return dataclasses.replace(solver, lambda0=lam)


def stronger(weight: Sequence[float], factor: float) -> tuple[float, ...]:
    """The six pose weights (w_x, w_y, w_z, w_rx, w_ry, w_rz) with the orientation's times ``factor``.

    Args:
        weight: (w_p [N/m], w_R [N·m/rad]) or the six weights of a planner on pose coordinates.
        factor: The retry's :attr:`PoseRetry.factor` (1: the weights as given).
    """
    w = tuple(float(v) for v in weight)
    w = (w[0],) * 3 + (w[1],) * 3 if len(w) == 2 else w
    return w[:3] + tuple(v * factor for v in w[3:])


@dataclasses.dataclass(frozen=True, eq=False)
class Retried:
    """A batch's first motion, the retry of its misses, and the answer kept per element.

    Attributes:
        trajectory: The kept answers' motions (each from θ(0)), one element per batch element.
        first: The first motion of every element.
        retry: The retry's motions of the elements in ``retried`` (in that order), or None.
        retried: (B,) the elements that were retried (first answer outside the tolerance).
        kept: (B,) the elements whose retry answer was kept (better by the measure).
        q_first: (B,) the success measure q of the first answers (success: q <= 1).
        q_retry: (B,) and of the retry's answers; NaN where not retried.
    """

    trajectory: Trajectory
    first: Trajectory
    retry: Trajectory | None
    retried: torch.Tensor
    kept: torch.Tensor
    q_first: torch.Tensor
    q_retry: torch.Tensor

    @classmethod
    def alone(cls, traj: Trajectory) -> Retried:
        """A run without a retry: nothing retried, q not measured (NaN)."""
        none, nan = (
            torch.zeros(len(traj.status), dtype=torch.bool),
            torch.full((len(traj.status),), math.nan, dtype=torch.float64),
        )
        return cls(traj, traj, None, none, none, nan, nan)

    @property
    def q(self) -> torch.Tensor:
        """(B,) the success measure of the kept answers."""
        return torch.where(self.kept, self.q_retry, self.q_first)

    def arrays(self) -> dict[str, torch.Tensor]:
        """What ``trajectory.npz`` records of the retry: ``retried``, ``retry_kept``, the q's."""
        return {
            "retried": self.retried,
            "retry_kept": self.kept,
            "q_first": self.q_first,
            "q_retry": self.q_retry,
        }

    def lines(self, factor: float, limit: int = 16) -> list[str]:
        """One line per retried element (the first ``limit``) and a count: which answer was kept."""
        out = []
        for b in self.retried.nonzero()[:, 0].tolist()[:limit]:
            which = "the retry's" if bool(self.kept[b]) else "the first"
            out.append(
                f"[{b}] retried at {factor:g}x the orientation weights and λ(0): q = "
                f"{float(self.q_first[b]):.3g} first, {float(self.q_retry[b]):.3g} retry; "
                f"{which} answer kept"
            )
        out.append(
            f"retry: {int(self.retried.sum())} of {self.retried.numel()} retried, the retry's "
            f"answer kept for {int(self.kept.sum())} (the smaller q = max(distance / "
            "position_tol, angle / angle_tol))"
        )
        return out


def retry_misses(
    motion: Callable[[float, torch.Tensor | None], Trajectory],
    retry: PoseRetry | None,
    required: Sequence[bool] = (True,),
) -> Retried:
    """The first motion, and the retry of the elements it misses; per element the better kept.

    The rule of the module docstring, for any run on pose coordinates: an element's success
    measure q is the largest over the ``required`` points of max(|p* − p| / position_tol,
    angle(R, R*) / angle_tol) at the motion's final row (against the final targets); an element
    with q > 1 is run again by ``motion`` from the same θ(0) with the orientation weights times
    ``retry.factor`` and λ(0) times ``retry.factor`` (:func:`stronger`, :func:`stronger_pull`),
    and the retry's answer is kept where its q is smaller (the first on a tie).

    Args:
        motion: ``motion(factor, elements)``: the motions of the batch elements ``elements``
            ((b,) indices; None: all B) from their θ(0), with every pose planner's orientation
            weights and λ(0) times ``factor`` (:func:`stronger`, :func:`stronger_pull`; 1: as
            given).
        retry: The retry and its measure; None: no retry (the measure of :class:`PoseRetry`).
        required: (n,) which subsystems' points q measures (at least one).

    Raises:
        ConfigError: A bad ``retry`` (one line naming the field).
    """
    measure = retry or PoseRetry()
    try:
        measure.check()
    except ValueError as exc:
        raise ConfigError(f"retry.{exc}") from exc
    mask = torch.tensor(required, dtype=torch.bool)

    def q_of(traj: Trajectory) -> torch.Tensor:
        dist, ang = pose_distance(traj.final("points"), traj.final("targets"))  # (b, n)
        return measure.measure(dist, ang)[:, mask].amax(-1)

    first = motion(1.0, None)
    q_first = q_of(first)
    retried = (q_first > 1) & (retry is not None)
    kept = torch.zeros_like(retried)
    q_retry = torch.full_like(q_first, math.nan)
    second = None
    if retry is not None and bool(retried.any()):
        idx = retried.nonzero()[:, 0]
        second = motion(retry.factor, idx)
        q_retry[idx] = q_of(second)
        kept[idx] = q_retry[idx] < q_first[idx]
    slot = torch.cumsum(retried.long(), 0) - 1
    parts = [
        second.element(int(slot[b])) if second is not None and kept[b] else first.element(b)
        for b in range(q_first.numel())
    ]
    return Retried(Trajectory.cat(parts), first, second, retried, kept, q_first, q_retry)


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
    """Drive ``point`` to each pose goal from θ(0); retry the misses once (:func:`retry_misses`).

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
    point = VirtualPoint(arm.n_joints) if point is None else point
    floor = solver.tol / 10 if min_distance is None else min_distance
    goals = goals.reshape(-1, 6)
    theta0 = theta0.to(goals).expand(goals.shape[0], -1)

    def motion(factor: float, idx: torch.Tensor | None) -> Trajectory:
        which = slice(None) if idx is None else idx
        planner = PosePlanner(goals[which], weight=stronger(weight, factor), min_distance=floor)
        pull = solver if factor == 1.0 else stronger_pull(solver, factor)
        gen = Generator([PoseGroup(arm, [point], [planner])], arm.limits(), pull)
        return gen.run(theta0[which])

    run = retry_misses(motion, retry)
    dist, ang = pose_distance(run.trajectory.final("points")[:, 0], goals)
    return PoseSolution(
        theta=run.trajectory.final("theta"),
        trajectory=run.trajectory,
        first=run.first,
        retry=run.retry,
        retried=run.retried,
        kept=run.kept,
        distance=dist,
        angle=ang,
        success=(retry or RETRY).measure(dist, ang) <= 1,
    )


def pose_goals(position: torch.Tensor, rotation: torch.Tensor) -> torch.Tensor:
    """Pose goals (..., 6) = (p, log R) from positions (..., 3) [m] and rotations (..., 3, 3)."""
    return torch.cat((position, rotations.log(rotation)), -1)


__all__ = [
    "POSE_SOLVER",
    "PoseRetry",
    "PoseSolution",
    "Retried",
    "pose_goals",
    "retry_misses",
    "solve_poses",
    "stronger",
    "stronger_pull",
]
