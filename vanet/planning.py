"""The end-point trajectory planning (ETP) part of each subsystem (Sec. III-A, Fig. 4(b)).

Every subsystem k plans its own desired virtual end-point X_v^{k*} and weighting matrix W^k (7) from
its own information only: its initial point, its current point and the time variable s. The
generator calls each planner once per accepted step and holds the plan fixed within the step, so
that the Lyapunov function V (9) is a function of the state alone during a step.

Every planner kind lives here, in :data:`PLANNERS`: the fixed-target planners of Figs. 8 and 9 -- a
goal (``goal``), the initial position (``hold``) and the manipulator base (``base``) -- and the
potential field among obstacles of Fig. 10 (``potential-field``, sensing through
:mod:`vanet.avoidance`). Each is built from its :class:`PlannerConfig` by the same
:meth:`Planner.from_config`. The weight schedule of Fig. 8 makes W inversely
proportional to the distance between the point and its target (the paper's [9]), which turns the
subsystem's error into an exact penalty: E = ½ w |X* - X| pulls with a constant force at any
distance, so the point reaches its target exactly instead of stopping at a penalty equilibrium (see
``docs/generation.md``).
"""

from __future__ import annotations

import dataclasses
from abc import ABC, abstractmethod
from collections.abc import Sequence
from typing import Any, Literal, NamedTuple

import torch

from vanet.avoidance import DEFAULT_FIELD, FieldConfig, Sensor, repulsion
from vanet.errors import ParameterError


class Plan(NamedTuple):
    """What a planner answers for one step.

    Attributes:
        target: (B, l) desired virtual end-point X_v^{k*} [m].
        weight: (B, l) diagonal of the weighting matrix W^k (7), >= 0.
    """

    target: torch.Tensor
    weight: torch.Tensor


@dataclasses.dataclass(frozen=True)
class PlannerConfig:
    """One subsystem's planner, chosen by ``kind`` from :data:`PLANNERS`.

    Attributes:
        kind: ``goal`` (a fixed desired point), ``hold`` (the initial position), ``base`` (the
            manipulator base, the origin of the task coordinates) or ``potential-field`` (away
            from the obstacles, and toward the goal if one is given: :mod:`vanet.avoidance`).
        goal: The desired point [m] of a ``goal`` planner (optional for ``potential-field``: the
            actual end-effector's), l coordinates.
        weight: w of W = diag(w) (7): one value for every coordinate or one per coordinate.
        schedule: ``constant`` (W = diag(w)) or ``inverse-distance`` (W = diag(w) / |X* - X|, the
            paper's schedule of Fig. 8).
        min_distance: Distance floor [m] of the ``inverse-distance`` schedule: within it W stays
            w / min_distance, so the error is smooth at the target (no chattering).
        required: Whether the point must reach its target for the motion to count as converged
            (default: goal planners yes, hold and base planners no: they state preferences).
    """

    kind: str = "goal"
    goal: tuple[float, ...] | None = None
    weight: float | tuple[float, ...] = 1.0
    schedule: Literal["constant", "inverse-distance"] = "constant"
    min_distance: float = 1e-5
    required: bool | None = None

    def check(self) -> None:
        """A known kind, a goal exactly for ``goal`` planners, positive weights and floor."""
        if self.kind not in PLANNERS:
            raise ValueError(f"kind: must be one of {', '.join(PLANNERS)}, got {self.kind!r}")
        if self.goal is None and self.kind == "goal":
            raise ValueError("goal: a 'goal' planner needs a goal")
        if self.goal is not None and self.kind in ("hold", "base"):
            raise ValueError(f"goal: a {self.kind!r} planner takes no goal")
        weights = self.weight if isinstance(self.weight, tuple) else (self.weight,)
        if not weights or any(not w >= 0 for w in weights) or not any(w > 0 for w in weights):
            raise ValueError(f"weight: must be >= 0 and not all zero, got {self.weight!r}")
        if not self.min_distance > 0:
            raise ValueError(f"min_distance: must be > 0, got {self.min_distance}")


class Planner(ABC):
    """The ETP part of one subsystem: X_v^{k*} and W^k from the subsystem's own point only.

    :meth:`plan` must depend only on its arguments and the initial point: the generator may call
    it again for a state it has already planned (after a rejected step).

    Args:
        weight: (l,) or scalar w of W = diag(w).
        schedule: ``constant`` or ``inverse-distance`` (W = diag(w) / max(|X* - X|, min_distance)).
        min_distance: Floor [m] of the inverse-distance schedule.
        required: Whether the point must reach its target for convergence (None: the class's
            :attr:`required`).
    """

    #: Whether points of this planner must reach their targets for the motion to converge.
    required: bool = True

    def __init__(
        self,
        weight: float | tuple[float, ...] = 1.0,
        schedule: str = "constant",
        min_distance: float = 1e-5,
        required: bool | None = None,
    ):
        self.weight = weight
        self.schedule = schedule
        self.min_distance = min_distance
        if required is not None:
            self.required = required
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
            dist = (target - x).norm(dim=-1, keepdim=True).clamp_min(self.min_distance)
            w = w / dist
        return Plan(target, w)

    @classmethod
    def from_config(
        cls,
        cfg: PlannerConfig,
        task_dim: int,
        obstacles: Sequence = (),
        field: FieldConfig = DEFAULT_FIELD,
    ) -> Planner:
        """Build the planner of ``cfg`` for points with ``task_dim`` coordinates (every kind).

        Args:
            cfg: The planner's section.
            task_dim: l, the coordinates of its point (and of its goal).
            obstacles: The task space's obstacles (sensed by ``potential-field`` planners only).
            field: The run's potential field (``potential-field`` planners only).
        """
        if isinstance(cfg.weight, tuple) and len(cfg.weight) not in (1, task_dim):
            raise ParameterError(f"weight: expected 1 or {task_dim} values, got {len(cfg.weight)}")
        if cfg.goal is not None and len(cfg.goal) != task_dim:
            raise ParameterError(f"goal: expected {task_dim} coordinates, got {len(cfg.goal)}")
        common: dict[str, Any] = {
            "weight": cfg.weight,
            "schedule": cfg.schedule,
            "min_distance": cfg.min_distance,
            "required": cfg.required,
        }
        return cls(**common, **cls._own(cfg, obstacles, field))

    @classmethod
    def _own(cls, cfg: PlannerConfig, obstacles: Sequence, field: FieldConfig) -> dict[str, Any]:
        """The arguments of this kind beyond weight, schedule, min_distance and required."""
        return {}


class GoalPlanner(Planner):
    """A fixed desired point G (Figs. 8 and 9).

    Args:
        goal: (l,) or (B, l) desired point [m].
        **kwargs: Weight and schedule, as :class:`Planner`.
    """

    def __init__(self, goal, **kwargs):
        super().__init__(**kwargs)
        self.goal = goal

    def target(self, x: torch.Tensor, s: torch.Tensor) -> torch.Tensor:
        """G, broadcast to (B, l)."""
        return torch.as_tensor(self.goal, dtype=x.dtype, device=x.device).expand_as(x)

    @classmethod
    def _own(cls, cfg: PlannerConfig, obstacles: Sequence, field: FieldConfig) -> dict[str, Any]:
        """The goal (no obstacles sensed)."""
        return {"goal": cfg.goal}


class HoldPlanner(Planner):
    """Keep the initial position: X^{k*} = X^k(0) (Fig. 8(c)); a preference, not required."""

    required = False

    def target(self, x: torch.Tensor, s: torch.Tensor) -> torch.Tensor:
        """X^k(0), (B, l)."""
        if self.x0 is None:
            raise RuntimeError("HoldPlanner.target called before reset(x0)")
        return self.x0


class BasePlanner(Planner):
    """Pull toward the manipulator base, the origin of the task coordinates (Fig. 8(d)).

    A preference, not required.
    """

    required = False

    def target(self, x: torch.Tensor, s: torch.Tensor) -> torch.Tensor:
        """The origin, (B, l)."""
        return torch.zeros_like(x)


class PotentialFieldPlanner(Planner):
    r"""Desired point and weight of one subsystem from its own point, goal and sensed obstacles (Fig. 10).

    The paper says only that the desired position of each virtual end-point "is determined by a
    direction opposing to the obstacles, and the one for the actual end-effector is based on a
    composing vector of the direction opposing to the obstacles and the direction toward the goal
    ... like a kind of the artificial potential field approach". The planner is built from its own
    point X, its own goal G (if it has one) and the obstacles it senses, and it is called with its
    own point only: it knows nothing of the other subsystems. With R(X) the repulsion of
    :func:`vanet.avoidance.repulsion`, a virtual end-point (no goal) plans a step of at most L along
    R, with a weight that grows with |R| (the priority of points near obstacles):

    .. math::
        X^* = X + L \frac{R}{\max(1, |R|)}, \qquad W = \frac{w}{L} \max(1, |R|), \qquad
        W (X^* - X) = w R .

    The actual end-effector (goal G, ρ = |G - X|) composes the goal direction with the repulsion,
    which fades out within ρ0 of the goal so that a goal near an obstacle stays an equilibrium (the
    remedy of Ge and Cui for goals non-reachable with obstacles nearby); W follows Fig. 8's
    schedule:

    .. math::
        X^* = G + ρ \min(1, ρ/ρ_0) R, \qquad W = w / ρ, \qquad
        W (X^* - X) = w \left[\frac{G - X}{ρ} + \min(1, ρ/ρ_0) R\right] .

    Both subsystems thus push with the same units: a pull of size w toward G, a barrier w R. Far
    from obstacles the end-effector's planner is exactly the ``goal`` planner with the
    inverse-distance schedule, and a virtual end-point has no target of its own (X^* = X, E = 0).

    Args:
        obstacles: What the subsystem senses (objects with ``point_distance``).
        goal: (l,) or (B, l) goal G [m] of the actual end-effector; None for a virtual end-point.
        field: Influence distance, gain and step length.
        weight: w of W (scalar or per coordinate).
        schedule: For a goal: ``inverse-distance`` (W = w / |G - X|, Fig. 8) or ``constant``.
        min_distance: Floor [m] of the inverse-distance schedule.
        required: Whether the point must reach its target for convergence (default: only a point
            with a goal; a virtual end-point's step away from obstacles is a preference).
    """

    def __init__(
        self,
        obstacles: Sequence = (),
        goal=None,
        field: FieldConfig = DEFAULT_FIELD,
        weight: float | tuple[float, ...] = 1.0,
        schedule: str = "inverse-distance",
        min_distance: float = 1e-5,
        required: bool | None = None,
    ):
        required = goal is not None if required is None else required
        super().__init__(weight, schedule, min_distance, required)
        field.check()
        self.sensor = Sensor(obstacles)
        self.goal = goal
        self.field = field

    @classmethod
    def _own(cls, cfg: PlannerConfig, obstacles: Sequence, field: FieldConfig) -> dict[str, Any]:
        """The goal (if any), the obstacles it senses and the run's field."""
        return {"obstacles": obstacles, "goal": cfg.goal, "field": field}

    def target(self, x: torch.Tensor, s: torch.Tensor) -> torch.Tensor:
        """X^{k*} (B, l) [m], as :meth:`plan`."""
        return self.plan(x, s).target

    def plan(self, x: torch.Tensor, s: torch.Tensor) -> Plan:
        """X^{k*} and the diagonal of W^k (B, l) for the current point ``x`` (B, l)."""
        r = repulsion(x, self.sensor, self.field)  # (B, l)
        w = torch.as_tensor(self.weight, dtype=x.dtype, device=x.device).expand_as(x)
        if self.goal is None:
            size = r.norm(dim=-1, keepdim=True).clamp_min(1.0)
            return Plan(x + self.field.step * r / size, w * size / self.field.step)
        goal = torch.as_tensor(self.goal, dtype=x.dtype, device=x.device).expand_as(x)
        rho = (goal - x).norm(dim=-1, keepdim=True)
        fade = (rho / self.field.influence).clamp_max(1.0)
        if self.schedule == "inverse-distance":
            w = w / rho.clamp_min(self.min_distance)
        return Plan(goal + rho * fade * r, w)


#: Planner kinds by name, as YAML writes them.
PLANNERS: dict[str, type[Planner]] = {
    "goal": GoalPlanner,
    "hold": HoldPlanner,
    "base": BasePlanner,
    "potential-field": PotentialFieldPlanner,
}


def build_planner(
    cfg: PlannerConfig,
    task_dim: int,
    obstacles: Sequence = (),
    field: FieldConfig = DEFAULT_FIELD,
) -> Planner:
    """The planner ``cfg`` names, for points with ``task_dim`` coordinates, among ``obstacles``."""
    return PLANNERS[cfg.kind].from_config(cfg, task_dim, obstacles, field)
