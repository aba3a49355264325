"""The end-point trajectory planning (ETP) part of each subsystem (Sec. III-A, Fig. 4(b)).

:mod:`~vanet.planning.planners` (the planners, chosen by name from :data:`PLANNERS`),
:mod:`~vanet.planning.field` (the potential field among obstacles and the outcome of a run),
:mod:`~vanet.planning.obstacles` (obstacles and exact distances to link segments).
"""

from vanet.planning.field import DEFAULT_FIELD, Assessment, FieldConfig, Outcome, assess
from vanet.planning.obstacles import Box, Box3D, Capsule, Capsule3D, Circle, Sphere, clearance
from vanet.planning.planners import (
    PLANNERS,
    BasePlanner,
    GoalPlanner,
    HoldPlanner,
    Plan,
    Planner,
    PlannerConfig,
    PosePlanner,
    PotentialFieldPlanner,
    build_planner,
)

__all__ = [
    "DEFAULT_FIELD",
    "PLANNERS",
    "Assessment",
    "BasePlanner",
    "Box",
    "Box3D",
    "Capsule",
    "Capsule3D",
    "Circle",
    "FieldConfig",
    "GoalPlanner",
    "HoldPlanner",
    "Outcome",
    "Plan",
    "Planner",
    "PlannerConfig",
    "PosePlanner",
    "PotentialFieldPlanner",
    "Sphere",
    "assess",
    "build_planner",
    "clearance",
]
