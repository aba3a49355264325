"""vanet: virtual-arm networks for redundant manipulators (Tsuji, Nakayama & Ito, 1997).

The objects a user composes, importable from here:

- arms and virtual points: :class:`Link`, :class:`PlanarArm`, :class:`ChainArm` (a URDF chain),
  :class:`VirtualPoint`, :class:`VirtualArmSet` (Fig. 2's :class:`Case` analysis);
- the subsystems' networks: :class:`ExactNetwork`, :class:`MLPNetwork` (Fig. 3),
  :class:`CumulativeNetwork` (Fig. 5(a)), :class:`RecursiveNetwork` (Fig. 5(b)),
  :class:`SpatialNetwork`, and :func:`load_network` for a trained checkpoint;
- trajectory generation (Sec. III): :class:`Generator` with :class:`SolverConfig`, the planners
  (:class:`GoalPlanner`, :class:`HoldPlanner`, :class:`BasePlanner`,
  :class:`PotentialFieldPlanner`), giving a :class:`Trajectory` with a :class:`Status`;
- control on the arm's dynamics (Sec. IV): :class:`PlanarDynamics`, :class:`Subsystems`,
  :class:`Multiplier`, :class:`Controller` and :func:`simulate`, giving a :class:`ControlResult`;
- the errors, all :class:`VanetError`.

Configs become runs in :mod:`vanet.app.recipes`. Only the arms, the virtual points and the errors are
imported with ``vanet`` itself; every other name is imported on first use (pytorch-kinematics, for
instance, only with :class:`ChainArm`).
"""

from __future__ import annotations

import importlib
from typing import TYPE_CHECKING, Any

from vanet.arms import Link, PlanarArm
from vanet.arms.virtual import Case, CaseReport, VirtualArmSet, VirtualPoint
from vanet.errors import ArmError, CheckpointError, ConfigError, VanetError

if TYPE_CHECKING:
    from vanet.app.recipes.train_recipe import load_network
    from vanet.arms.chain import ChainArm
    from vanet.control import Controller, ControlResult, Multiplier, Subsystems, simulate
    from vanet.dynamics.planar_dynamics import PlanarDynamics
    from vanet.generation import Generator, SolverConfig, Status, Trajectory
    from vanet.networks import (
        CumulativeNetwork,
        ExactNetwork,
        KinematicsNetwork,
        MLPNetwork,
        RecursiveNetwork,
        SpatialNetwork,
    )
    from vanet.planning.field_planner import PotentialFieldPlanner
    from vanet.planning.fixed_targets import BasePlanner, GoalPlanner, HoldPlanner

__version__ = "0.1.0"

#: Where each lazily imported name lives.
_LAZY = {
    "ChainArm": "vanet.arms.chain",
    "KinematicsNetwork": "vanet.networks",
    "ExactNetwork": "vanet.networks",
    "MLPNetwork": "vanet.networks",
    "CumulativeNetwork": "vanet.networks",
    "RecursiveNetwork": "vanet.networks",
    "SpatialNetwork": "vanet.networks",
    "load_network": "vanet.app.recipes.train_recipe",
    "Generator": "vanet.generation",
    "SolverConfig": "vanet.generation",
    "Status": "vanet.generation",
    "Trajectory": "vanet.generation",
    "GoalPlanner": "vanet.planning.planners",
    "HoldPlanner": "vanet.planning.planners",
    "BasePlanner": "vanet.planning.planners",
    "PotentialFieldPlanner": "vanet.planning.planners",
    "PlanarDynamics": "vanet.dynamics.planar_dynamics",
    "Subsystems": "vanet.control",
    "Multiplier": "vanet.control",
    "Controller": "vanet.control",
    "simulate": "vanet.control",
    "ControlResult": "vanet.control",
}


def __getattr__(name: str) -> Any:
    """Import a public name on first use (see :data:`_LAZY`)."""
    module = _LAZY.get(name)
    if module is None:
        raise AttributeError(f"module 'vanet' has no attribute {name!r}")
    value = getattr(importlib.import_module(module), name)
    globals()[name] = value
    return value


def __dir__() -> list[str]:
    return sorted(__all__)


__all__ = [
    "ArmError",
    "BasePlanner",
    "Case",
    "CaseReport",
    "ChainArm",
    "CheckpointError",
    "ConfigError",
    "ControlResult",
    "Controller",
    "CumulativeNetwork",
    "ExactNetwork",
    "Generator",
    "GoalPlanner",
    "HoldPlanner",
    "KinematicsNetwork",
    "Link",
    "MLPNetwork",
    "Multiplier",
    "PlanarArm",
    "PlanarDynamics",
    "PotentialFieldPlanner",
    "RecursiveNetwork",
    "SolverConfig",
    "SpatialNetwork",
    "Status",
    "Subsystems",
    "Trajectory",
    "VanetError",
    "VirtualArmSet",
    "VirtualPoint",
    "__version__",
    "load_network",
    "simulate",
]
