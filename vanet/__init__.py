"""vanet: virtual-arm networks for redundant manipulators (Tsuji, Nakayama & Ito, 1997).

The three jobs, each in a few lines (``docs/api.md``)::

    import vanet

    arm = vanet.PlanarArm.uniform(5, 0.4)                      # Fig. 1: five 0.4 m links
    points = [vanet.VirtualPoint.joint(j) for j in range(2, 6)] + [vanet.VirtualPoint(5)]
    result = vanet.train(arm, points, vanet.TrainOptions(iterations=100))   # Fig. 5(b)
    vanet.save_network(result.network, "recursive.pt", arm)
    net = vanet.load_network("recursive.pt", arm=arm)
    traj = vanet.generate(arm, [vanet.VirtualPoint(5)], [vanet.GoalPlanner((-0.2, 0.6))],
                          theta0=[0.3] * 5, network=net)      # Fig. 8(a), learned networks

The objects a user composes, importable from here:

- arms and virtual points: :class:`Link`, :class:`PlanarArm`, :class:`ChainArm` (a URDF chain),
  :class:`VirtualPoint`, :class:`VirtualArmSet` (Fig. 2's :class:`Case` analysis);
- the subsystems' networks: :class:`ExactNetwork`, :class:`MLPNetwork` (Fig. 3),
  :class:`CumulativeNetwork` (Fig. 5(a)), :class:`RecursiveNetwork` (Fig. 5(b)),
  :class:`SpatialNetwork`; :func:`save_network` and :func:`load_network`;
- training (Sec. III-A.1): :func:`train` (or :class:`Trainer`) with :class:`TrainOptions`,
  :class:`NetworkOptions` and :class:`DataConfig`, giving a :class:`TrainResult`;
- trajectory generation (Sec. III): :func:`generate` (or :func:`compose` for the
  :class:`Generator`) with :class:`SolverConfig` and the planners (:class:`GoalPlanner`,
  :class:`HoldPlanner`, :class:`BasePlanner`, :class:`PotentialFieldPlanner` among the obstacles
  :class:`Circle`, :class:`Capsule`, :class:`Box`, :class:`Sphere`, :class:`Capsule3D`,
  :class:`Box3D` with its :class:`FieldConfig`, :class:`PosePlanner`), giving a
  :class:`Trajectory` with a :class:`Status` per element; pose goals of one point:
  :func:`solve_poses` (:func:`pose_goals`, :class:`PoseRetry`, :class:`PoseSolution`);
- control on the arm's dynamics (Sec. IV): :class:`PlanarDynamics`, :class:`Subsystems`,
  :class:`Multiplier`, :class:`Controller` and :func:`simulate` with :class:`ControlOptions`,
  giving a :class:`ControlResult`; or all of it in one call, :func:`control_arm`;
- the errors, all :class:`VanetError`; a constructor's bad argument is an :class:`ArgumentError`
  naming it.

Only the arms, the virtual points and the errors are imported with ``vanet`` itself; every other
name is imported on first use (pytorch-kinematics only with :class:`ChainArm`; matplotlib and
TensorBoard never by these names). The command line (``vanet train``, ``vanet generate``, ...) is
:mod:`vanet.app`, a client of this API.
"""

from __future__ import annotations

import importlib
from typing import TYPE_CHECKING, Any

from vanet.arms import Link, PlanarArm
from vanet.arms.virtual import Case, CaseReport, VirtualArmSet, VirtualPoint
from vanet.errors import ArgumentError, ArmError, CheckpointError, ConfigError, VanetError

if TYPE_CHECKING:
    from vanet.arms.chain import ChainArm
    from vanet.control import (
        Controller,
        ControlOptions,
        ControlResult,
        Multiplier,
        Subsystems,
        control_arm,
        simulate,
    )
    from vanet.dynamics.planar_dynamics import PlanarDynamics
    from vanet.generation import Generator, SolverConfig, Status, Trajectory
    from vanet.generation.compose import compose, generate
    from vanet.generation.pose_solve import PoseRetry, PoseSolution, pose_goals, solve_poses
    from vanet.networks import (
        CumulativeNetwork,
        ExactNetwork,
        KinematicsNetwork,
        MLPNetwork,
        RecursiveNetwork,
        SpatialNetwork,
    )
    from vanet.networks.persistence import load_network, save_network
    from vanet.planning.field import FieldConfig
    from vanet.planning.field_planner import PotentialFieldPlanner
    from vanet.planning.fixed_targets import BasePlanner, GoalPlanner, HoldPlanner
    from vanet.planning.obstacles import Box, Box3D, Capsule, Capsule3D, Circle, Sphere
    from vanet.planning.pose_planner import PosePlanner
    from vanet.training.backprop import History, TrainOptions, TrainResult
    from vanet.training.teaching_data import DataConfig
    from vanet.training.trainer import NetworkOptions, Trainer, train

__version__ = "0.1.0"

#: Where each lazily imported name lives.
_LAZY = {
    "ChainArm": "vanet.arms.chain",
    # the subsystems' networks, saved and loaded
    "KinematicsNetwork": "vanet.networks",
    "ExactNetwork": "vanet.networks",
    "MLPNetwork": "vanet.networks",
    "CumulativeNetwork": "vanet.networks",
    "RecursiveNetwork": "vanet.networks",
    "SpatialNetwork": "vanet.networks",
    "save_network": "vanet.networks.persistence",
    "load_network": "vanet.networks.persistence",
    # training
    "train": "vanet.training.trainer",
    "Trainer": "vanet.training.trainer",
    "NetworkOptions": "vanet.training.trainer",
    "TrainOptions": "vanet.training.backprop",
    "TrainResult": "vanet.training.backprop",
    "History": "vanet.training.backprop",
    "DataConfig": "vanet.training.teaching_data",
    # trajectory generation
    "generate": "vanet.generation.compose",
    "compose": "vanet.generation.compose",
    "Generator": "vanet.generation",
    "SolverConfig": "vanet.generation",
    "Status": "vanet.generation",
    "Trajectory": "vanet.generation",
    "solve_poses": "vanet.generation.pose_solve",
    "pose_goals": "vanet.generation.pose_solve",
    "PoseRetry": "vanet.generation.pose_solve",
    "PoseSolution": "vanet.generation.pose_solve",
    # planners, obstacles and the potential field
    "GoalPlanner": "vanet.planning.fixed_targets",
    "HoldPlanner": "vanet.planning.fixed_targets",
    "BasePlanner": "vanet.planning.fixed_targets",
    "PotentialFieldPlanner": "vanet.planning.field_planner",
    "PosePlanner": "vanet.planning.pose_planner",
    "FieldConfig": "vanet.planning.field",
    "Circle": "vanet.planning.obstacles",
    "Capsule": "vanet.planning.obstacles",
    "Box": "vanet.planning.obstacles",
    "Sphere": "vanet.planning.obstacles",
    "Capsule3D": "vanet.planning.obstacles",
    "Box3D": "vanet.planning.obstacles",
    # control on the arm's dynamics
    "PlanarDynamics": "vanet.dynamics.planar_dynamics",
    "Subsystems": "vanet.control",
    "Multiplier": "vanet.control",
    "Controller": "vanet.control",
    "simulate": "vanet.control",
    "ControlResult": "vanet.control",
    "ControlOptions": "vanet.control",
    "control_arm": "vanet.control",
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
    "ArgumentError",
    "ArmError",
    "BasePlanner",
    "Box",
    "Box3D",
    "Capsule",
    "Capsule3D",
    "Case",
    "CaseReport",
    "ChainArm",
    "CheckpointError",
    "Circle",
    "ConfigError",
    "ControlOptions",
    "ControlResult",
    "Controller",
    "CumulativeNetwork",
    "DataConfig",
    "ExactNetwork",
    "FieldConfig",
    "Generator",
    "GoalPlanner",
    "History",
    "HoldPlanner",
    "KinematicsNetwork",
    "Link",
    "MLPNetwork",
    "Multiplier",
    "NetworkOptions",
    "PlanarArm",
    "PlanarDynamics",
    "PoseRetry",
    "PoseSolution",
    "PosePlanner",
    "PotentialFieldPlanner",
    "RecursiveNetwork",
    "SolverConfig",
    "SpatialNetwork",
    "Sphere",
    "Status",
    "Subsystems",
    "TrainOptions",
    "TrainResult",
    "Trainer",
    "Trajectory",
    "VanetError",
    "VirtualArmSet",
    "VirtualPoint",
    "__version__",
    "compose",
    "control_arm",
    "generate",
    "load_network",
    "pose_goals",
    "save_network",
    "simulate",
    "solve_poses",
    "train",
]
