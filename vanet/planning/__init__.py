"""The end-point trajectory planning (ETP) part of each subsystem (Sec. III-A, Fig. 4(b)).

:mod:`~vanet.planning.planners` (the registry :data:`PLANNERS` and the planners' options record),
:mod:`~vanet.planning.base_planner` (the planners' contract), the planners one per seam
(:mod:`~vanet.planning.fixed_targets` of Figs. 8 and 9, :mod:`~vanet.planning.field_planner` of
Fig. 10, :mod:`~vanet.planning.pose_planner` on pose coordinates),
:mod:`~vanet.planning.field` (the potential field among obstacles and the outcome of a run),
:mod:`~vanet.planning.obstacles` (obstacles and exact distances to link segments).
"""

from vanet.planning.base_planner import Plan, Planner
from vanet.planning.field import DEFAULT_FIELD, Assessment, FieldConfig, Outcome, assess
from vanet.planning.field_planner import PotentialFieldPlanner
from vanet.planning.fixed_targets import BasePlanner, GoalPlanner, HoldPlanner
from vanet.planning.obstacles import Box, Box3D, Capsule, Capsule3D, Circle, Sphere, clearance
from vanet.planning.planners import PLANNERS, PlannerConfig, build_planner
from vanet.planning.pose_planner import PosePlanner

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
