"""Planners by name: the registry :data:`PLANNERS`, a planner's options record and :func:`build_planner`.

A config names each subsystem's planner by its kind (``goal``, ``hold``, ``base``,
``potential-field``, ``pose``); :class:`PlannerConfig` is that record and :func:`build_planner`
turns it into the planner object, the same one a Python user composes directly:

- the fixed-target planners of Figs. 8 and 9 (:mod:`vanet.planning.fixed_targets`): a goal, the
  initial position, the manipulator base;
- the potential field among obstacles of Fig. 10 (:mod:`vanet.planning.field_planner`);
- a pose goal on pose task coordinates, l = 6 (:mod:`vanet.planning.pose_planner`,
  ``docs/spatial.md``).

Every kind is registered here, by import, so a config names a planner with no import order to
respect. A record's defaults are its planner class's: a field left out (``schedule``,
``min_distance``) takes the default of the kind's constructor, so that a planner built from a
config and one built in Python with the same arguments are the same planner.
"""

from __future__ import annotations

import dataclasses
import inspect
from collections.abc import Sequence
from typing import Any, Literal

import torch

from vanet.arms.rotations import OrientationConfig
from vanet.errors import ParameterError
from vanet.planning.base_planner import POSE_DIM, Planner
from vanet.planning.field import DEFAULT_FIELD, FieldConfig
from vanet.planning.field_planner import PotentialFieldPlanner
from vanet.planning.fixed_targets import BasePlanner, GoalPlanner, HoldPlanner
from vanet.planning.pose_planner import PosePlanner

#: Planner kinds by name, as YAML writes them.
PLANNERS: dict[str, type[Planner]] = {
    "goal": GoalPlanner,
    "hold": HoldPlanner,
    "base": BasePlanner,
    "potential-field": PotentialFieldPlanner,
    "pose": PosePlanner,
}


def default(kind: str, argument: str) -> Any:
    """The default of ``argument`` in the constructor of the planner ``kind``."""
    return inspect.signature(PLANNERS[kind]).parameters[argument].default


@dataclasses.dataclass(frozen=True)
class PlannerConfig:
    """One subsystem's planner, chosen by ``kind`` from :data:`PLANNERS`.

    Attributes:
        kind: ``goal`` (a fixed desired point), ``hold`` (the initial position), ``base`` (the
            manipulator base, the origin of the task coordinates), ``potential-field`` (away
            from the obstacles, and toward the goal if one is given: :mod:`vanet.planning.field`)
            or ``pose`` (a position and/or orientation goal on pose coordinates, l = 6).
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
            paper's schedule of Fig. 8). Default (None): the kind's, ``inverse-distance`` for
            the planners with a goal (``goal``, ``potential-field``, ``pose``), ``constant`` for
            the preferences (``hold``, ``base``).
        min_distance: Distance floor [m] of the ``inverse-distance`` schedule: within it W stays
            w / min_distance, so the error is smooth at the target (no chattering). Default
            (None): the kind's (1e-5 m).
        required: Whether the point must reach its target for the motion to count as converged
            (default: goal planners yes, hold and base planners no: they state preferences).
    """

    kind: str = "goal"
    goal: tuple[float, ...] | None = None
    orientation: OrientationConfig | None = None
    weight: float | tuple[float, ...] = 1.0
    schedule: Literal["constant", "inverse-distance"] | None = None
    min_distance: float | None = None
    required: bool | None = None

    def __post_init__(self) -> None:
        self.check()
        for name in ("schedule", "min_distance"):  # the kind's own defaults
            if getattr(self, name) is None:
                object.__setattr__(self, name, default(self.kind, name))

    def check(self) -> None:
        """A known kind, a goal exactly for ``goal`` planners, positive weights and floor."""
        if self.kind not in PLANNERS:
            raise ParameterError(f"kind: must be one of {', '.join(PLANNERS)}, got {self.kind!r}")
        if self.goal is None and self.kind == "goal":
            raise ParameterError("goal: a 'goal' planner needs a goal")
        if self.goal is not None and self.kind in ("hold", "base"):
            raise ParameterError(f"goal: a {self.kind!r} planner takes no goal")
        if self.orientation is not None and self.kind not in ("pose", "potential-field"):
            hint = " (a pose goal is kind: pose)" if self.kind == "goal" else ""
            raise ParameterError(f"orientation: a {self.kind!r} planner takes no orientation{hint}")
        if self.kind == "pose" and self.goal is None and self.orientation is None:
            raise ParameterError(
                "goal: a 'pose' planner needs a goal (position), an orientation or both"
            )
        weights = self.weight if isinstance(self.weight, tuple) else (self.weight,)
        if not weights or any(not w >= 0 for w in weights) or not any(w > 0 for w in weights):
            raise ParameterError(f"weight: must be >= 0 and not all zero, got {self.weight!r}")
        if self.min_distance is not None and not self.min_distance > 0:
            raise ParameterError(f"min_distance: must be > 0, got {self.min_distance}")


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
        raise ParameterError(
            f"weight: on pose coordinates give (w_p [N/m], w_R [N·m/rad]) or 6 values, got "
            f"{cfg.weight!r}"
        )
    if cfg.kind == "pose" and cfg.goal is None and any(w[:3]):
        raise ParameterError(
            f"weight: a pose planner without a goal has zero position weights, got {w}"
        )
    if cfg.kind in ("pose", "potential-field") and cfg.orientation is None and any(w[3:]):
        raise ParameterError(
            f"weight: a {cfg.kind!r} planner without an orientation has zero orientation "
            f"weights, got {w}"
        )
    return w


def _own(cfg: PlannerConfig, pose: bool, obstacles: Sequence, field: FieldConfig) -> dict[str, Any]:
    """The constructor arguments of ``cfg``'s kind beyond weight, schedule, floor and required."""
    if cfg.kind == "goal":
        return {"goal": cfg.goal, "pose": pose}
    if cfg.kind == "potential-field":
        turn = None if cfg.orientation is None else cfg.orientation.rotvec_of()
        return {
            "obstacles": obstacles,
            "goal": cfg.goal,
            "field": field,
            "orientation": turn,
            "pose": pose,
        }
    if cfg.kind == "pose":  # the goal (p*, φ*) from goal and orientation, and which it gives
        place = torch.tensor(cfg.goal or (0.0, 0.0, 0.0), dtype=torch.float64)
        turn = torch.zeros(3) if cfg.orientation is None else cfg.orientation.rotvec_of()
        goal = torch.cat((place, turn.to(torch.float64)))
        return {"goal": goal, "controls": (cfg.goal is not None, cfg.orientation is not None)}
    return {"pose": pose}  # hold, base


def build_planner(
    cfg: PlannerConfig,
    task_dim: int,
    obstacles: Sequence = (),
    field: FieldConfig = DEFAULT_FIELD,
) -> Planner:
    """The planner ``cfg`` names, for points with ``task_dim`` coordinates, among ``obstacles``.

    Args:
        cfg: The planner's record.
        task_dim: l, the coordinates of its point (and of its goal).
        obstacles: The task space's obstacles (sensed by ``potential-field`` planners only).
        field: The run's potential field (``potential-field`` planners only).

    Raises:
        ParameterError: The record does not fit points with ``task_dim`` coordinates.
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
            raise ParameterError(f"weight: expected 1 or {task_dim} values, got {len(cfg.weight)}")
        if cfg.orientation is not None:
            raise ParameterError("orientation: needs pose task coordinates (arm orientation: true)")
        weight = cfg.weight
    if cfg.goal is not None and len(cfg.goal) != (3 if pose else task_dim):
        want = "3 (the position)" if pose else str(task_dim)
        raise ParameterError(f"goal: expected {want} coordinates, got {len(cfg.goal)}")
    common: dict[str, Any] = {
        "weight": weight,
        "schedule": cfg.schedule,
        "min_distance": cfg.min_distance,
        "required": cfg.required,
    }
    return PLANNERS[cfg.kind](**common, **_own(cfg, pose, obstacles, field))


__all__ = ["PLANNERS", "PlannerConfig", "build_planner", "default", "pose_weights"]
