"""The end-point trajectory planning (ETP) part of each subsystem (Sec. III-A, Fig. 4(b)).

Every subsystem k plans its own desired virtual end-point X_v^{k*} and weighting matrix W^k (7) from
its own information only: its initial point, its current point and the time variable s. The
generator calls each planner once per accepted step and holds the plan fixed within the step, so
that the Lyapunov function V (9) is a function of the state alone during a step.

Every planner kind lives here, in :data:`PLANNERS`: the fixed-target planners of Figs. 8 and 9 -- a
goal (``goal``), the initial position (``hold``) and the manipulator base (``base``) -- the
potential field among obstacles of Fig. 10 (``potential-field``, sensing through
:mod:`vanet.planning.field`) and, on pose task coordinates (l = 6, ``docs/spatial.md``), a pose goal
(``pose``). Each is built from its :class:`PlannerConfig` by the same :meth:`Planner.from_config`.

On pose coordinates X = (p, φ = log R) rotation vectors are never subtracted: the generator's pose
groups measure the error with :func:`vanet.generation.pose.pose_error`, and the inverse-distance schedule
divides the position weights by |p* − p| and the orientation weights by the angle between R and R*
(each its own exact penalty). The weight schedule of Fig. 8 makes W inversely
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

from vanet.arms import rotations
from vanet.arms.rotations import OrientationConfig
from vanet.errors import ArgumentError, ParameterError
from vanet.planning.field import DEFAULT_FIELD, FieldConfig, Sensor, repulsion

#: l of pose task coordinates (x, y, z, φx, φy, φz).
POSE_DIM = 6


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
            manipulator base, the origin of the task coordinates), ``potential-field`` (away
            from the obstacles, and toward the goal if one is given: :mod:`vanet.planning.field`) or
            ``pose`` (a position and/or orientation goal on pose coordinates, l = 6).
        goal: The desired point [m] of a ``goal`` planner (optional for ``potential-field``: the
            actual end-effector's), l coordinates; on pose coordinates the position (x, y, z)
            of a ``pose`` or ``potential-field`` planner.
        orientation: The target orientation of a ``pose`` or ``potential-field`` planner on pose
            coordinates (:class:`OrientationConfig`).
        weight: w of W = diag(w) (7): one value for every coordinate or one per coordinate; on
            pose coordinates (w_p [N/m], w_R [N·m/rad]) or six values (a scalar would mix the
            units), zero on the part a planner does not control (a pose planner without a
            goal or an orientation, a potential field without an orientation).
        schedule: ``constant`` (W = diag(w)) or ``inverse-distance`` (W = diag(w) / |X* - X|, the
            paper's schedule of Fig. 8).
        min_distance: Distance floor [m] of the ``inverse-distance`` schedule: within it W stays
            w / min_distance, so the error is smooth at the target (no chattering).
        required: Whether the point must reach its target for the motion to count as converged
            (default: goal planners yes, hold and base planners no: they state preferences).
    """

    kind: str = "goal"
    goal: tuple[float, ...] | None = None
    orientation: OrientationConfig | None = None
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
        if self.orientation is not None and self.kind not in ("pose", "potential-field"):
            hint = " (a pose goal is kind: pose)" if self.kind == "goal" else ""
            raise ValueError(f"orientation: a {self.kind!r} planner takes no orientation{hint}")
        if self.kind == "pose" and self.goal is None and self.orientation is None:
            raise ValueError(
                "goal: a 'pose' planner needs a goal (position), an orientation or both"
            )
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
        pose: The points have pose coordinates (p, φ = log R), l = 6: the inverse-distance
            schedule divides the position weights by |p* − p| and the orientation weights by the
            angle between R and R* (:func:`scale`).
    """

    #: Whether points of this planner must reach their targets for the motion to converge.
    required: bool = True

    def __init__(
        self,
        weight: float | tuple[float, ...] = 1.0,
        schedule: str = "constant",
        min_distance: float = 1e-5,
        required: bool | None = None,
        pose: bool = False,
    ):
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
        pose = task_dim == POSE_DIM
        if pose and cfg.kind == "goal":
            raise ParameterError(
                "kind: 'goal' on pose coordinates (l = 6): use kind: pose, with goal (the "
                "position) and orientation"
            )
        if pose:
            weight: float | tuple[float, ...] = pose_weights(cfg)
        else:
            if cfg.kind == "pose":
                raise ParameterError(
                    f"kind: 'pose' needs pose task coordinates (l = 6: a spatial URDF arm with "
                    f"orientation: true); this arm's points have l = {task_dim}"
                )
            if isinstance(cfg.weight, tuple) and len(cfg.weight) not in (1, task_dim):
                raise ParameterError(
                    f"weight: expected 1 or {task_dim} values, got {len(cfg.weight)}"
                )
            if cfg.orientation is not None:
                raise ParameterError(
                    "orientation: needs pose task coordinates (arm orientation: true)"
                )
            weight = cfg.weight
        if cfg.goal is not None and len(cfg.goal) != (3 if pose else task_dim):
            want = "3 (the position)" if pose else str(task_dim)
            raise ParameterError(f"goal: expected {want} coordinates, got {len(cfg.goal)}")
        common: dict[str, Any] = {
            "weight": weight,
            "schedule": cfg.schedule,
            "min_distance": cfg.min_distance,
            "required": cfg.required,
            "pose": pose,
        }
        return cls(**common, **cls._own(cfg, obstacles, field))

    @classmethod
    def _own(cls, cfg: PlannerConfig, obstacles: Sequence, field: FieldConfig) -> dict[str, Any]:
        """The arguments of this kind beyond weight, schedule, min_distance and required."""
        return {}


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


def pose_weights(cfg: PlannerConfig) -> tuple[float, ...]:
    """The six weights (w_x, w_y, w_z [N/m], w_rx, w_ry, w_rz [N·m/rad]) of a planner on poses.

    ``weight`` is (w_p, w_R) or six values; a scalar is refused (it would mix metres and
    radians). The parts a planner does not control (a pose planner's missing goal or
    orientation, a potential field's missing orientation) must have zero weights.
    """
    w = cfg.weight if isinstance(cfg.weight, tuple) else (cfg.weight,)
    if len(w) == 2:
        w = (w[0],) * 3 + (w[1],) * 3
    if len(w) != POSE_DIM:
        raise ValueError(
            f"weight: on pose coordinates give (w_p [N/m], w_R [N·m/rad]) or 6 values, got "
            f"{cfg.weight!r}"
        )
    if cfg.kind == "pose" and cfg.goal is None and any(w[:3]):
        raise ValueError(
            f"weight: a pose planner without a goal has zero position weights, got {w}"
        )
    if cfg.kind in ("pose", "potential-field") and cfg.orientation is None and any(w[3:]):
        raise ValueError(
            f"weight: a {cfg.kind!r} planner without an orientation has zero orientation "
            f"weights, got {w}"
        )
    return w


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
    :func:`vanet.planning.field.repulsion`, a virtual end-point (no goal) plans a step of at most L along
    R with a weight that grows with |R|, X* = X + L R / max(1, |R|), W = w max(1, |R|) / L; the
    actual end-effector (goal G, ρ = |G - X|) composes the goal direction with the repulsion,
    X* = G + ρ min(1, ρ/ρ0) R, W = w / ρ (the equations and their reasons: :mod:`vanet.planning.field`).
    Far from obstacles the end-effector's planner is exactly the ``goal`` planner with the
    inverse-distance schedule, and a virtual end-point has no target of its own (X* = X, E = 0).

    Args:
        obstacles: What the subsystem senses (objects with ``point_distance``).
        goal: (l,) or (B, l) goal G [m] of the actual end-effector; None for a virtual end-point.
        field: Influence distance, gain and step length.
        weight: w of W (scalar or per coordinate).
        schedule: For a goal: ``inverse-distance`` (W = w / |G - X|, Fig. 8) or ``constant``.
        min_distance: Floor [m] of the inverse-distance schedule.
        required: Whether the point must reach its target for convergence (default: only a point
            with a goal; a virtual end-point's step away from obstacles is a preference).
        pose: The point has pose coordinates (p, φ), l = 6: the obstacles are sensed by the
            position p, and the orientation is planned as :class:`PosePlanner` plans it.
        orientation: (3,) or (B, 3) target rotation vector φ* = log R* on pose coordinates, or
            None (orientation free: weight 0).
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
        pose: bool = False,
        orientation=None,
    ):
        required = goal is not None if required is None else required
        super().__init__(weight, schedule, min_distance, required, pose)
        field.check()
        self.sensor = Sensor(obstacles)
        self.goal = goal
        self.orientation = orientation
        self.field = field

    @classmethod
    def _own(cls, cfg: PlannerConfig, obstacles: Sequence, field: FieldConfig) -> dict[str, Any]:
        """The goal (if any), its orientation (pose coordinates), the obstacles and the field."""
        turn = None if cfg.orientation is None else cfg.orientation.rotvec_of()
        return {"obstacles": obstacles, "goal": cfg.goal, "field": field, "orientation": turn}

    def target(self, x: torch.Tensor, s: torch.Tensor) -> torch.Tensor:
        """X^{k*} (B, l) [m], as :meth:`plan`."""
        return self.plan(x, s).target

    def retarget(self, goals: torch.Tensor) -> None:
        """A goal per batch element (B, l); on pose coordinates (B, 6) sets position and orientation."""
        if not self.pose:
            self.goal = goals
            return
        self.goal = goals[..., :3]
        if self.orientation is not None:
            self.orientation = goals[..., 3:]

    def plan(self, x: torch.Tensor, s: torch.Tensor) -> Plan:
        """X^{k*} and the diagonal of W^k (B, l) for the current point ``x`` (B, l).

        On pose coordinates the position (B, 3) is planned among the obstacles as above and the
        orientation as a ``pose`` planner's (its target R*, or the current φ with zero weight).
        """
        w = torch.as_tensor(self.weight, dtype=x.dtype, device=x.device).expand_as(x)
        if not self.pose:
            return self._position(x, w)
        place = self._position(x[:, :3], w[:, :3])
        if self.orientation is None:
            turn = x[:, 3:]
        else:
            turn = torch.as_tensor(self.orientation, dtype=x.dtype, device=x.device)
            turn = turn.expand_as(x[:, 3:])
        wr = w[:, 3:]
        if self.schedule == "inverse-distance":
            angle = scale(torch.cat((x[:, :3], turn), -1), x, pose=True)[:, 3:]
            wr = wr / angle.clamp_min(self.min_distance)
        return Plan(torch.cat((place.target, turn), -1), torch.cat((place.weight, wr), -1))

    def _position(self, x: torch.Tensor, w: torch.Tensor) -> Plan:
        """The plan of Fig. 10 for positions ``x`` (B, p) with weights ``w`` (B, p)."""
        r = repulsion(x, self.sensor, self.field)  # (B, p)
        if self.goal is None:
            size = r.norm(dim=-1, keepdim=True).clamp_min(1.0)
            return Plan(x + self.field.step * r / size, w * size / self.field.step)
        goal = torch.as_tensor(self.goal, dtype=x.dtype, device=x.device).expand_as(x)
        rho = (goal - x).norm(dim=-1, keepdim=True)
        fade = (rho / self.field.influence).clamp_max(1.0)
        if self.schedule == "inverse-distance":
            w = w / rho.clamp_min(self.min_distance)
        return Plan(goal + rho * fade * r, w)


class PosePlanner(Planner):
    """A fixed pose goal on pose coordinates X = (p, φ = log R): target X* = (p*, φ*).

    The generator's pose groups measure the error as e = (p* − p, log(Rᵀ R*)) (never φ* − φ,
    :func:`vanet.generation.pose.pose_error`); the inverse-distance schedule of Fig. 8 divides each part of
    W by its own distance (:func:`scale`), so that each is an exact penalty.

    Args:
        goal: (6,) or (B, 6) target (p* [m], φ* [rad]); an uncontrolled part's entries are
            ignored (the target keeps the current value there).
        weight: (w_p, w_R) [N/m, N·m/rad], or 6 values (w_x, w_y, w_z, w_rx, w_ry, w_rz), per axis
            of the point's frame for the orientation.
        schedule: ``inverse-distance`` or ``constant``.
        min_distance: Floor [m, rad] of the inverse-distance schedule.
        required: Whether the point must reach its target for convergence (default yes).
        pose: Must be True (the planner exists on pose coordinates only).
        controls: Which parts (position, orientation) the goal gives; the other's weights are 0.
    """

    def __init__(
        self,
        goal,
        weight: Sequence[float] = (1.0, 1.0),
        schedule: str = "inverse-distance",
        min_distance: float = 1e-5,
        required: bool | None = None,
        pose: bool = True,
        controls: tuple[bool, bool] = (True, True),
    ):
        w = tuple(float(v) for v in weight)
        if len(w) == 2:
            w = (w[0],) * 3 + (w[1],) * 3
        bad = {
            "weight": (len(w) != POSE_DIM or any(not v >= 0 for v in w) or not any(w))
            and f"expected 2 or 6 values >= 0, not all zero, got {weight!r}",
            "schedule": schedule not in ("constant", "inverse-distance")
            and f"must be constant or inverse-distance, got {schedule!r}",
            "pose": not pose and "must be True: a PosePlanner plans pose coordinates",
        }
        for name, why in bad.items():
            if why:
                raise ArgumentError(f"{name}: {why}", name, why)
        super().__init__(w, schedule, min_distance, required, pose=True)
        self.goal = goal
        self.controls = tuple(bool(c) for c in controls)

    @classmethod
    def _own(cls, cfg: PlannerConfig, obstacles: Sequence, field: FieldConfig) -> dict[str, Any]:
        """The goal (p*, φ*) from ``goal`` and ``orientation``, and which parts they give."""
        place = torch.zeros(3, dtype=torch.float64) if cfg.goal is None else torch.tensor(cfg.goal)
        turn = torch.zeros(3) if cfg.orientation is None else cfg.orientation.rotvec_of()
        goal = torch.cat((place.to(torch.float64), turn.to(torch.float64)))
        return {"goal": goal, "controls": (cfg.goal is not None, cfg.orientation is not None)}

    def target(self, x: torch.Tensor, s: torch.Tensor) -> torch.Tensor:
        """X* (B, 6), the current value in an uncontrolled part."""
        goal = torch.as_tensor(self.goal, dtype=x.dtype, device=x.device).expand_as(x)
        if all(self.controls):
            return goal
        keep = torch.tensor(self.controls, device=x.device).repeat_interleave(3)
        return torch.where(keep, goal, x)


#: Planner kinds by name, as YAML writes them.
PLANNERS: dict[str, type[Planner]] = {
    "goal": GoalPlanner,
    "hold": HoldPlanner,
    "base": BasePlanner,
    "potential-field": PotentialFieldPlanner,
    "pose": PosePlanner,
}


def build_planner(
    cfg: PlannerConfig,
    task_dim: int,
    obstacles: Sequence = (),
    field: FieldConfig = DEFAULT_FIELD,
) -> Planner:
    """The planner ``cfg`` names, for points with ``task_dim`` coordinates, among ``obstacles``."""
    return PLANNERS[cfg.kind].from_config(cfg, task_dim, obstacles, field)
