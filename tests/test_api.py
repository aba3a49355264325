"""The Python API (docs/api.md): each job from ``import vanet`` gives what the command gives.

Objects built in Python with the library's defaults run bitwise the same motions as the shipped
configs through the command line; a network trained in Python, saved and loaded in a fresh
process gives bitwise the same outputs; training resumes bitwise; ``import vanet`` stays cheap.
"""

from __future__ import annotations

import json
import subprocess
import sys

import numpy as np
import pytest
import torch
from conftest import CONFIGS, ROOT

import vanet
from vanet.app.cli import main
from vanet.app.config import load_config
from vanet.app.recipes import generate_recipe
from vanet.arms import rotations
from vanet.errors import CheckpointError
from vanet.networks.persistence import MAGIC, read_payload

ARM = vanet.PlanarArm.uniform(5, 0.4)  # Fig. 1 (configs/arms/planar5.yaml)
EE = vanet.VirtualPoint(5)
JOINTS = [vanet.VirtualPoint.joint(j) for j in range(2, 6)]
FIG8C = [
    vanet.VirtualPoint.midpoint(1),
    *(
        q
        for j in range(2, 6)
        for q in (vanet.VirtualPoint.joint(j), vanet.VirtualPoint.midpoint(j))
    ),
    EE,
]
G = (-0.2, 0.6)
THETA0 = [0.3] * 5
SOLVER = vanet.SolverConfig(lambda0=10.0)


def same_motion(a: vanet.Trajectory, b: vanet.Trajectory) -> bool:
    """Bitwise: every recorded row, the counts, the steps and the statuses."""
    return (
        a.data.keys() == b.data.keys()
        and all(torch.equal(a.data[k], b.data[k]) for k in a.data)
        and torch.equal(a.counts, b.counts)
        and torch.equal(a.steps, b.steps)
        and a.status == b.status
    )


def config_motion(name: str) -> vanet.Trajectory:
    """The motion ``vanet generate configs/<name>.yaml`` computes (before writing its files)."""
    cfg = load_config(CONFIGS / f"{name}.yaml", generate_recipe.GenerateConfig)
    return generate_recipe.motions(cfg, progress=False).trajectory


@pytest.mark.slow
def test_fig8a_with_the_defaults_is_the_commands_file_bitwise(tmp_path):
    """The issue's case: Fig. 8(a) in Python with the defaults ended 77 mm short of G when the
    goal planner's default was a constant W; now its default is the configs' rule, 1/distance."""
    traj = vanet.generate(ARM, [EE], [vanet.GoalPlanner(G)], THETA0, solver=SOLVER)
    out = tmp_path / "fig8a"
    assert main(["generate", str(CONFIGS / "fig8a.yaml"), "--out", str(out), "--quiet"]) == 0
    saved = np.load(out / "trajectory.npz")
    for key, value in traj.arrays().items():
        expected = np.asarray(value)
        assert saved[key].dtype == expected.dtype and np.array_equal(
            saved[key], expected, equal_nan=expected.dtype.kind == "f"
        ), key
    assert traj.status == (vanet.Status.CONVERGED,)
    assert float(traj.error[0, -1]) <= SOLVER.tol  # at G within the goal tolerance


@pytest.mark.slow
def test_fig8c_holds_and_fig8d_base_equal_the_configs():
    holds = [vanet.HoldPlanner(weight=0.1) for _ in FIG8C[:-1]] + [vanet.GoalPlanner(G)]
    assert same_motion(
        vanet.generate(ARM, FIG8C, holds, THETA0, solver=SOLVER), config_motion("fig8c")
    )
    bases = [vanet.BasePlanner(weight=0.1) for _ in FIG8C[:-1]] + [vanet.GoalPlanner(G)]
    assert same_motion(
        vanet.generate(ARM, FIG8C, bases, THETA0, solver=SOLVER), config_motion("fig8d")
    )


def test_fig9s_limits_and_a_batch_of_goals_equal_the_configs():
    tight = [vanet.Link(0.4)] * 3 + [
        vanet.Link(0.4, limits=(-torch.pi / 6, torch.pi / 6)),
        vanet.Link(0.4, limits=(-torch.pi / 9, torch.pi / 9)),
    ]
    arm9 = vanet.PlanarArm(tight)
    traj = vanet.generate(arm9, [EE], [vanet.GoalPlanner(G)], THETA0, solver=SOLVER)
    assert same_motion(traj, config_motion("fig9"))
    cfg = load_config(
        CONFIGS / "fig8a.yaml", generate_recipe.GenerateConfig, ["generation.random_goals=3"]
    )
    goals = generate_recipe.batch_goals(cfg, ARM)  # three reachable goals, seed 0
    batch = vanet.generate(ARM, [EE], [vanet.GoalPlanner(G)], THETA0, goals=goals, solver=SOLVER)
    assert same_motion(batch, generate_recipe.motions(cfg, progress=False).trajectory)


@pytest.mark.slow
def test_fig10a_among_obstacles_equals_the_config():
    discs = [vanet.Circle((0.12, 1.02), 0.14), vanet.Circle((0.2, 0.47), 0.12)]
    discs.append(vanet.Circle((0.75, 1.32), 0.14))
    field = vanet.FieldConfig(influence=0.15, gain=3.0, step=0.05)
    planners = [vanet.PotentialFieldPlanner(discs, field=field) for _ in FIG8C[:-1]]
    planners.append(vanet.PotentialFieldPlanner(discs, G, field))
    traj = vanet.generate(ARM, FIG8C, planners, THETA0, solver=SOLVER)
    assert same_motion(traj, config_motion("fig10a"))


@pytest.mark.slow
def test_the_iiwas_pose_goal_equals_the_config():
    iiwa = vanet.ChainArm.from_urdf("iiwa14.urdf", orientation=True)
    quaternion = (-0.26667959, 0.94481741, 0.14710968, 0.12066813)
    position = torch.tensor([0.654515, 0.309821, 0.359784], dtype=torch.float64)
    goal = vanet.pose_goals(position, rotations.from_quaternion(quaternion))
    planners = [
        vanet.HoldPlanner(weight=(0.1,) * 3 + (0.0,) * 3, pose=True),  # the elbow's position
        vanet.PosePlanner(goal, weight=(1.0, 0.1)),
    ]
    points = [vanet.VirtualPoint.joint(4), vanet.VirtualPoint(7)]
    theta0 = [0.0, 0.5, 0.0, -1.2, 0.0, 0.8, 0.0]
    solver = vanet.SolverConfig(lambda0=100.0, tol=1e-3)
    traj = vanet.generate(iiwa, points, planners, theta0, solver=solver)
    assert same_motion(traj, config_motion("iiwa14_pose"))


def test_a_trained_network_drives_generation_as_its_checkpoint_does(tmp_path):
    """Fig. 8(b) on networks trained in Python equals the config run on the saved file."""
    result = vanet.train(ARM, [*JOINTS, EE], vanet.TrainOptions(iterations=3))
    path = tmp_path / "recursive.pt"
    vanet.save_network(result.network, path, ARM)
    net = vanet.load_network(path, arm=ARM)
    goals = [vanet.GoalPlanner(G), vanet.GoalPlanner(G)]
    points = [vanet.VirtualPoint.joint(3), EE]
    traj = vanet.generate(ARM, points, goals, THETA0, network=net, solver=SOLVER)
    cfg = load_config(
        CONFIGS / "fig8b_trained.yaml",
        generate_recipe.GenerateConfig,
        [f"generation.network={path}"],
    )
    assert same_motion(traj, generate_recipe.motions(cfg, progress=False).trajectory)


LOADER = """
import sys, torch, vanet
net = vanet.load_network(sys.argv[1], arm=vanet.PlanarArm.uniform(5, 0.4))
theta = torch.load(sys.argv[2])
points, jacobian = net.points_and_jacobian(theta)
torch.save({"forward": net(theta), "points": points, "jacobian": jacobian}, sys.argv[3])
"""


@pytest.mark.slow
@pytest.mark.parametrize("kind", ["recursive", "cumulative", "mlp"])
def test_a_network_saved_in_python_loads_bitwise_in_a_fresh_process(kind, tmp_path):
    options = vanet.TrainOptions(iterations=2, batch_size=25)
    data = vanet.DataConfig(grid=(0.0, 1.0, 2.0))
    network = vanet.NetworkOptions(kind, hidden=(16, 16))
    trained = vanet.train(ARM, [*JOINTS, EE], options, network, data).network
    vanet.save_network(trained, tmp_path / "net.pt", ARM)
    theta = torch.rand(16, 5, dtype=torch.float64, generator=torch.Generator().manual_seed(3))
    torch.save(theta, tmp_path / "theta.pt")
    args = [str(tmp_path / n) for n in ("net.pt", "theta.pt", "out.pt")]
    subprocess.run([sys.executable, "-c", LOADER, *args], check=True, cwd=ROOT)
    fresh = torch.load(tmp_path / "out.pt")
    points, jacobian = trained.points_and_jacobian(theta)
    with torch.no_grad():
        assert torch.equal(fresh["forward"], trained(theta))
    assert torch.equal(fresh["points"], points) and torch.equal(fresh["jacobian"], jacobian)


def test_training_resumes_bitwise_from_its_checkpoint(tmp_path):
    data = vanet.DataConfig(grid=(0.0, 1.0, 2.0))
    path = tmp_path / "checkpoint.pt"
    whole = vanet.train(
        ARM, [*JOINTS, EE], vanet.TrainOptions(iterations=6, batch_size=20), data=data
    )
    first = vanet.TrainOptions(iterations=4, batch_size=20, checkpoint_every=2)
    vanet.train(ARM, [*JOINTS, EE], first, data=data, checkpoint=path)
    more = vanet.TrainOptions(iterations=6, batch_size=20)
    resumed = vanet.train(ARM, [*JOINTS, EE], more, data=data, checkpoint=path, resume=True)
    assert torch.equal(resumed.network.weight, whole.network.weight)
    for a, b in zip(resumed.history, whole.history):
        assert torch.equal(a, b) if a is not None else b is None
    with pytest.raises(CheckpointError, match=r"was trained with options.lr = 1e-05, not 0.001"):
        other = vanet.TrainOptions(iterations=6, batch_size=20, lr=1e-3)
        vanet.train(ARM, [*JOINTS, EE], other, data=data, checkpoint=path, resume=True)


def test_a_file_of_an_earlier_vanet_is_refused_with_what_to_do(tmp_path):
    old = tmp_path / "old.pt"
    old.write_bytes(b"vanet-checkpoint 1\n" + b"0" * 64 + b"\n" + b"payload")
    with pytest.raises(CheckpointError) as refused:
        vanet.load_network(old)
    text = str(refused.value)
    assert text.startswith(f"{old}: written by an earlier vanet") and "train" in text
    assert "\n" not in text


def test_a_network_file_holds_no_config_and_checks_the_arm(tmp_path):
    net = vanet.NetworkOptions("cumulative").build(ARM, [EE])
    vanet.save_network(net, tmp_path / "a.pt", ARM)
    vanet.save_network(net, tmp_path / "b.pt")  # no arm recorded
    payload = read_payload(tmp_path / "a.pt")
    assert set(payload) == {"network", "arm"}
    assert set(payload["network"]) == {"kind", "arguments", "state"}
    assert (tmp_path / "a.pt").read_bytes().startswith(MAGIC)
    longer = vanet.PlanarArm([vanet.Link(0.4)] * 4 + [vanet.Link(0.5)])
    with pytest.raises(CheckpointError, match=r"link lengths \[0.4, 0.4, 0.4, 0.4, 0.4\] m"):
        vanet.load_network(tmp_path / "a.pt", arm=longer)
    vanet.load_network(tmp_path / "b.pt", arm=longer)  # lengths not recorded: joints and l only
    with pytest.raises(CheckpointError, match="network of a 5-link arm with l = 2, not a 3-link"):
        vanet.load_network(tmp_path / "b.pt", arm=vanet.PlanarArm.uniform(3, 0.4))


CHEAP = """
import json, sys
import vanet
heavy = ("pytorch_kinematics", "matplotlib", "tensorboard", "torch.utils.tensorboard")
before = [m for m in heavy if m in sys.modules]
for name in vanet.__all__:
    if name != "ChainArm":  # pytorch-kinematics (which imports matplotlib) comes with it
        getattr(vanet, name)
after = [m for m in heavy if m in sys.modules]
print(json.dumps({"before": before, "after": after, "all": sorted(vanet.__all__), "dir": dir(vanet)}))
"""


@pytest.mark.slow
def test_import_vanet_is_cheap_and_every_public_name_resolves():
    out = subprocess.run(
        [sys.executable, "-c", CHEAP], capture_output=True, text=True, check=True, cwd=ROOT
    )
    seen = json.loads(out.stdout)
    assert seen["before"] == [] and seen["after"] == []
    assert seen["dir"] == seen["all"]
