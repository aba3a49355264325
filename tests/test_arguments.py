"""The error contract: every constructor a user composes refuses a bad argument with the project's
error, :class:`vanet.errors.ArgumentError`, naming the argument, in one line."""

from __future__ import annotations

import math

import pytest
import torch
from conftest import TABLE2

import vanet
from vanet.arms import Link, PlanarArm
from vanet.arms.rotations import OrientationConfig
from vanet.arms.virtual import VirtualArmSet, VirtualPoint
from vanet.errors import ArgumentError, VanetError
from vanet.networks import CumulativeNetwork, ExactNetwork, MLPNetwork, RecursiveNetwork, build
from vanet.networks.persistence import save_network
from vanet.planning.base_planner import Planner
from vanet.planning.field import FieldConfig
from vanet.planning.field_planner import PotentialFieldPlanner
from vanet.planning.fixed_targets import BasePlanner, GoalPlanner, HoldPlanner
from vanet.planning.obstacles import Box, Box3D, Capsule, Capsule3D, Circle, Sphere
from vanet.planning.planners import PlannerConfig, build_planner
from vanet.planning.pose_planner import PosePlanner
from vanet.training import DataConfig, NetworkOptions, Trainer, TrainOptions

ARM = PlanarArm(TABLE2)
EE = VirtualPoint(5)
PAPER = [VirtualPoint.joint(j) for j in range(2, 6)] + [EE]
GOAL = (-0.2, 0.6)
THETA0 = [0.3] * 5


def _go(**kwargs):
    """The API's one call with Fig. 8(a)'s scene, ``kwargs`` replacing its arguments."""
    args = {"arm": ARM, "points": [EE], "planners": [GoalPlanner(GOAL)], "theta0": THETA0}
    return vanet.generate(**{**args, **kwargs})


#: (id, the call, the argument it must name).
CASES = [
    # arms
    ("Link.length", lambda: Link(0.0), "length"),
    ("Link.mass", lambda: Link(1.0, mass=0.0), "mass"),
    ("Link.com", lambda: Link(1.0, com=2.0), "com"),
    ("Link.inertia", lambda: Link(1.0, inertia=-1.0), "inertia"),
    ("Link.limits", lambda: Link(1.0, limits=(1.0, 0.0)), "limits"),
    ("PlanarArm.links", lambda: PlanarArm([]), "links"),
    ("PlanarArm.links-kind", lambda: PlanarArm([0.4, 0.4]), "links"),
    ("PlanarArm.orientation", lambda: PlanarArm(TABLE2, orientation="yes"), "orientation"),
    ("VirtualPoint.link", lambda: VirtualPoint(0), "link"),
    ("VirtualPoint.at", lambda: VirtualPoint(1, at=0.0), "at"),
    ("VirtualPoint.joint", lambda: VirtualPoint.joint(1), "j"),
    ("VirtualArmSet.points", lambda: VirtualArmSet(ARM, ()), "points"),
    ("VirtualArmSet.points-beyond", lambda: VirtualArmSet(ARM, (VirtualPoint(6),)), "points"),
    ("VirtualArmSet.coordinates", lambda: VirtualArmSet(ARM, (EE,), ((True,),)), "coordinates"),
    ("OrientationConfig.rpy", lambda: OrientationConfig(rpy=(math.nan, 0.0, 0.0)), "rpy"),
    ("OrientationConfig.none", lambda: OrientationConfig(), "rpy"),
    (
        "OrientationConfig.quaternion",
        lambda: OrientationConfig(quaternion=(0, 0, 0, 2)),
        "quaternion",
    ),
    # networks
    ("ExactNetwork.arm", lambda: ExactNetwork(object(), [EE]), "arm"),
    ("ExactNetwork.points", lambda: ExactNetwork(ARM, [VirtualPoint(6)]), "points"),
    ("MLPNetwork.n_joints", lambda: MLPNetwork([EE], 0, 2), "n_joints"),
    ("MLPNetwork.task_dim", lambda: MLPNetwork([EE], 5, 0), "task_dim"),
    ("MLPNetwork.points", lambda: MLPNetwork([(5, 1.0)], 5, 2), "points"),
    ("MLPNetwork.hidden", lambda: MLPNetwork([EE], 5, 2, hidden=()), "hidden"),
    ("MLPNetwork.domain", lambda: MLPNetwork([EE], 5, 2, domain=torch.zeros(5, 2)), "domain"),
    ("MLPNetwork.dtype", lambda: MLPNetwork([EE], 5, 2, dtype=torch.int64), "dtype"),
    ("CumulativeNetwork.task_dim", lambda: CumulativeNetwork([EE], 5, 3), "task_dim"),
    ("RecursiveNetwork.init", lambda: RecursiveNetwork([EE], 5, 2, init=(1.0, 0.0)), "init"),
    ("build.kind", lambda: build("exact", [EE], 5, 2), "kind"),
    ("save_network.network", lambda: save_network(ExactNetwork(ARM, [EE]), "x.pt"), "network"),
    # training
    ("TrainOptions.iterations", lambda: TrainOptions(iterations=0), "iterations"),
    ("TrainOptions.lr", lambda: TrainOptions(lr=0.0), "lr"),
    ("TrainOptions.momentum", lambda: TrainOptions(momentum=1.0), "momentum"),
    ("TrainOptions.optimizer", lambda: TrainOptions(optimizer="rmsprop"), "optimizer"),
    ("TrainOptions.dtype", lambda: TrainOptions(dtype="float16"), "dtype"),
    ("NetworkOptions.kind", lambda: NetworkOptions("exact"), "kind"),
    ("NetworkOptions.init", lambda: NetworkOptions(init=(1.0, 0.0)), "init"),
    ("NetworkOptions.hidden", lambda: NetworkOptions("mlp", hidden=(0,)), "hidden"),
    ("DataConfig.grid", lambda: DataConfig(grid=()), "grid"),
    ("DataConfig.samples", lambda: DataConfig(sampling="random", samples=0), "samples"),
    ("DataConfig.range", lambda: DataConfig(range=(1.0, 0.0)), "range"),
    ("Trainer.points", lambda: Trainer(ARM, []), "points"),
    ("Trainer.options", lambda: Trainer(ARM, PAPER, "fast"), "options"),
    ("Trainer.checkpoint", lambda: Trainer(ARM, PAPER, resume=True), "checkpoint"),
    # planning
    ("GoalPlanner.schedule", lambda: GoalPlanner(GOAL, schedule="typo"), "schedule"),
    ("GoalPlanner.goal", lambda: GoalPlanner(None), "goal"),
    ("GoalPlanner.goal-nan", lambda: GoalPlanner((math.nan, 0.6)), "goal"),
    ("GoalPlanner.weight", lambda: GoalPlanner(GOAL, weight=-1.0), "weight"),
    ("GoalPlanner.weight-zero", lambda: GoalPlanner(GOAL, weight=(0.0, 0.0)), "weight"),
    ("GoalPlanner.min_distance", lambda: GoalPlanner(GOAL, min_distance=0.0), "min_distance"),
    ("HoldPlanner.weight", lambda: HoldPlanner(weight=math.inf), "weight"),
    ("BasePlanner.required", lambda: BasePlanner(required="no"), "required"),
    ("PotentialFieldPlanner.obstacles", lambda: PotentialFieldPlanner([1.0]), "obstacles"),
    ("PotentialFieldPlanner.field", lambda: PotentialFieldPlanner(field={}), "field"),
    (
        "PotentialFieldPlanner.orientation",
        lambda: PotentialFieldPlanner(orientation=(0.0, 0.0, 1.0)),
        "orientation",
    ),
    ("PosePlanner.weight", lambda: PosePlanner(torch.zeros(6), weight=(1.0, 2.0, 3.0)), "weight"),
    ("PosePlanner.goal", lambda: PosePlanner(torch.zeros(3)), "goal"),
    ("PosePlanner.pose", lambda: PosePlanner(torch.zeros(6), pose=False), "pose"),
    ("PosePlanner.controls", lambda: PosePlanner(torch.zeros(6), controls=(0, 0)), "controls"),
    ("PlannerConfig.kind", lambda: PlannerConfig(kind="typo"), "kind"),
    ("PlannerConfig.goal", lambda: PlannerConfig(kind="goal"), "goal"),
    (
        "PlannerConfig.min_distance",
        lambda: PlannerConfig(goal=GOAL, min_distance=0.0),
        "min_distance",
    ),
    ("build_planner.goal", lambda: build_planner(PlannerConfig(goal=(1.0, 2.0, 3.0)), 2), "goal"),
    ("FieldConfig.influence", lambda: FieldConfig(influence=0.0), "influence"),
    ("FieldConfig.gain", lambda: FieldConfig(gain=-1.0), "gain"),
    ("FieldConfig.circulation", lambda: FieldConfig(circulation=-1.0), "circulation"),
    ("FieldConfig.circulation nan", lambda: FieldConfig(circulation=float("nan")), "circulation"),
    ("Circle.radius", lambda: Circle((0.0, 0.0), 0.0), "radius"),
    ("Circle.center", lambda: Circle((0.0,), 1.0), "center"),
    ("Capsule.b", lambda: Capsule((0.0, 0.0), (math.inf, 0.0), 0.1), "b"),
    ("Box.half_extents", lambda: Box((0.0, 0.0), (0.0, 1.0)), "half_extents"),
    ("Sphere.radius", lambda: Sphere((0.0, 0.0, 0.0), -1.0), "radius"),
    ("Capsule3D.a", lambda: Capsule3D((0.0, 0.0), (0.0, 0.0, 1.0), 0.1), "a"),
    ("Box3D.rpy", lambda: Box3D((0.0, 0.0, 0.0), (1.0, 1.0, 1.0), rpy=(0.0, math.nan, 0.0)), "rpy"),
    # the API's entry points
    ("generate.planners", lambda: _go(planners=[]), "planners"),
    ("generate.planners-kind", lambda: _go(planners=[GOAL]), "planners"),
    ("generate.points", lambda: _go(points=[], planners=[]), "points"),
    ("generate.theta0", lambda: _go(theta0=[0.3] * 4), "theta0"),
    ("generate.goals", lambda: _go(goals=torch.zeros(3)), "goals"),
    ("generate.goals-none", lambda: _go(planners=[HoldPlanner()], goals=[GOAL]), "goals"),
    ("generate.fixed", lambda: _go(fixed=[6]), "fixed"),
    ("generate.failures", lambda: _go(failures={1: -1.0}), "failures"),
    ("generate.solver", lambda: _go(solver={"lambda0": 10.0}), "solver"),
    ("generate.solver-eta", lambda: _go(solver=vanet.SolverConfig(eta=-1.0)), "solver"),
    (
        "generate.network",
        lambda: _go(network=NetworkOptions().build(ARM, [VirtualPoint.joint(3)])),
        "network",
    ),
    ("train.options", lambda: vanet.train(ARM, PAPER, TrainOptions, NetworkOptions()), "options"),
]


@pytest.mark.parametrize(("call", "argument"), [c[1:] for c in CASES], ids=[c[0] for c in CASES])
def test_a_bad_argument_is_refused_naming_it(call, argument, tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)  # save_network's case must not write where the tests run
    with pytest.raises(ArgumentError) as refused:
        call()
    error = refused.value
    assert isinstance(error, VanetError)
    assert error.argument == argument
    assert error.reason and "\n" not in str(error)
    assert list(tmp_path.iterdir()) == []


def test_every_planner_kind_is_in_the_table():
    """A new planner class joins the table (the contract covers every kind of the registry)."""
    from vanet.planning.planners import PLANNERS

    named = {c[0].split(".")[0] for c in CASES}
    assert {cls.__name__ for cls in PLANNERS.values()} <= named
    assert issubclass(GoalPlanner, Planner)


def test_the_planner_schedule_typo_is_no_longer_read_as_constant():
    """The issue's case: ``GoalPlanner(schedule="typo")`` once ran with a constant W."""
    with pytest.raises(ArgumentError, match="schedule: must be constant or inverse-distance"):
        GoalPlanner(GOAL, schedule="typo")
