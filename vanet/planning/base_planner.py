"""The contract of every planner: the ETP part of one subsystem (Sec. III-A, Fig. 4(b)).

Every subsystem k plans its own desired virtual end-point X_v^{k*} and weighting matrix W^k (7) from
its own information only: its initial point, its current point and the time variable s. The
generator calls each planner once per accepted step and holds the plan fixed within the step, so
that the Lyapunov function V (9) is a function of the state alone during a step.

The weight schedule of Fig. 8 makes W inversely proportional to the distance between the point and
its target (the paper's [9]), which turns the subsystem's error into an exact penalty:
E = ½ w |X* - X| pulls with a constant force at any distance, so the point reaches its target
exactly instead of stopping at a penalty equilibrium (``docs/generation.md``). It is the default of
every planner with a goal; the preferences (``hold``, ``base``) keep W = diag(w).

On pose coordinates X = (p, φ = log R) rotation vectors are never subtracted: the generator's pose
groups measure the error with :func:`vanet.generation.pose.pose_error`, and the inverse-distance
schedule divides the position weights by |p* − p| and the orientation weights by the angle between
R and R* (each its own exact penalty; :func:`scale`).
"""

from __future__ import annotations

import math
from abc import ABC, abstractmethod
from typing import NamedTuple, NoReturn

import torch

from vanet.arms import rotations
from vanet.errors import ParameterError

#: l of pose task coordinates (x, y, z, φx, φy, φz).
POSE_DIM = 6
#: The weight schedules: W = diag(w), or W = diag(w) / |X* - X| (Fig. 8).
SCHEDULES = ("constant", "inverse-distance")


class Plan(NamedTuple):
    """What a planner answers for one step.

    Attributes:
        target: (B, l) desired virtual end-point X_v^{k*} [m].
        weight: (B, l) diagonal of the weighting matrix W^k (7), >= 0.
    """

    target: torch.Tensor
    weight: torch.Tensor


def refuse(argument: str, reason: str) -> NoReturn:
    """Raise the :class:`~vanet.errors.ParameterError` ``<argument>: <reason>``."""
    raise ParameterError(f"{argument}: {reason}")


def check_values(argument: str, values, ndim: tuple[int, ...] = (1, 2)) -> None:
    """Refuse ``values`` unless they are finite numbers with one of the dimensions ``ndim``."""
    try:
        t = torch.as_tensor(values, dtype=torch.float64)
    except (TypeError, ValueError, RuntimeError):
        refuse(argument, f"expected numbers, got {values!r}")
    if t.ndim not in ndim or t.numel() == 0:
        refuse(
            argument,
            f"expected a tensor of {' or '.join(f'{d} dims' for d in ndim)}, got shape {tuple(t.shape)}",
        )
    if not bool(torch.isfinite(t).all()):
        refuse(argument, f"must be finite, got {t.tolist()}")


class Planner(ABC):
    """The ETP part of one subsystem: X_v^{k*} and W^k from the subsystem's own point only.

    :meth:`plan` must depend only on its arguments and the initial point: the generator may call
    it again for a state it has already planned (after a rejected step).

    Args:
        weight: w of W = diag(w): a scalar or (l,) values, >= 0 and not all zero.
        schedule: ``constant`` or ``inverse-distance`` (W = diag(w) / max(|X* - X|, min_distance)).
        min_distance: Floor [m] of the inverse-distance schedule, > 0.
        required: Whether the point must reach its target for convergence (None: the class's
            :attr:`required`).
        pose: The points have pose coordinates (p, φ = log R), l = 6: the inverse-distance
            schedule divides the position weights by |p* − p| and the orientation weights by the
            angle between R and R* (:func:`scale`).

    Raises:
        ParameterError: An argument out of its range (the error names it).
    """

    #: Whether points of this planner must reach their targets for the motion to converge.
    required: bool = True

    @property
    def avoids(self) -> bool:
        """Whether the point only keeps off obstacles (the first level of ``composition: priority``)."""
        return False

    def __init__(
        self,
        weight: float | tuple[float, ...] = 1.0,
        schedule: str = "constant",
        min_distance: float = 1e-5,
        required: bool | None = None,
        pose: bool = False,
    ):
        check_values("weight", weight, (0, 1))
        w = torch.as_tensor(weight, dtype=torch.float64)
        if not bool((w >= 0).all()) or not bool((w > 0).any()):
            refuse("weight", f"must be >= 0 and not all zero, got {weight!r}")
        if schedule not in SCHEDULES:
            refuse("schedule", f"must be {' or '.join(SCHEDULES)}, got {schedule!r}")
        if not (isinstance(min_distance, (int, float)) and math.isfinite(min_distance)):
            refuse("min_distance", f"must be a finite number > 0, got {min_distance!r}")
        if not min_distance > 0:
            refuse("min_distance", f"must be > 0, got {min_distance}")
        if required is not None and not isinstance(required, bool):
            refuse("required", f"must be True, False or None, got {required!r}")
        if not isinstance(pose, bool):
            refuse("pose", f"must be True or False, got {pose!r}")
        self.weight = weight
        self.schedule = schedule
        self.min_distance = min_distance
        if required is not None:
            self.required = required
        self.pose = pose
        self.x0: torch.Tensor | None = None

    def reset(self, x0: torch.Tensor) -> None:
        """Start a motion whose initial virtual end-point is ``x0`` (B, l) [m]."""
        self.x0 = x0

    @abstractmethod
    def target(self, x: torch.Tensor, s: torch.Tensor) -> torch.Tensor:
        """Desired point (B, l) [m] for the current point ``x`` (B, l) at time variable ``s`` (B,)."""

    def plan(self, x: torch.Tensor, s: torch.Tensor) -> Plan:
        """The step's plan for the current point ``x`` (B, l) at ``s`` (B,)."""
        target = self.target(x, s)
        w = torch.as_tensor(self.weight, dtype=x.dtype, device=x.device).expand_as(x)
        if self.schedule == "inverse-distance":
            w = w / scale(target, x, self.pose).clamp_min(self.min_distance)
        return Plan(target, w)

    @property
    def has_goal(self) -> bool:
        """Whether the planner has a goal that a batch of goals replaces (:meth:`retarget`)."""
        return getattr(self, "goal", None) is not None

    def retarget(self, goals: torch.Tensor) -> None:
        """Replace the goal by one per batch element, ``goals`` (B, l) (a planner with a goal)."""
        self.goal = goals


def scale(target: torch.Tensor, x: torch.Tensor, pose: bool = False) -> torch.Tensor:
    """The distances of the inverse-distance schedule: (B, l), (B, l) -> (B, 1) or (B, 6).

    |X* − X| for every coordinate; on pose coordinates (``pose``) |p* − p| [m] for the position
    weights and the angle [rad] between R = exp φ and R* = exp φ* for the orientation weights.
    """
    if not pose:
        return (target - x).norm(dim=-1, keepdim=True)
    dist = (target[..., :3] - x[..., :3]).norm(dim=-1)
    ang = rotations.angle_between(x[..., 3:], target[..., 3:])
    return torch.stack((dist, ang), -1).repeat_interleave(3, -1)


__all__ = ["POSE_DIM", "SCHEDULES", "Plan", "Planner", "check_values", "refuse", "scale"]
