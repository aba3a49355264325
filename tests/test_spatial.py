"""Spatial arms: the KUKA iiwa 14 from URDF, the spatial structured network, generation on 7 DOF."""

from __future__ import annotations

import math

import numpy as np
import pytest
import torch
from conftest import CONFIGS
from iiwa_reference import AXES, FLANGE, LIMITS_DEG, Z_OFFSETS, reference_frames, within_limits

from vanet.app.cli import main
from vanet.app.config import ArmConfig, load_config
from vanet.arms.chain import ChainArm
from vanet.arms.virtual import VirtualPoint
from vanet.errors import ArmError
from vanet.generation import Generator, SolverConfig, Status
from vanet.networks import NETWORKS, ExactNetwork
from vanet.networks.spatial import SpatialNetwork, axis_rotation
from vanet.planning.fixed_targets import GoalPlanner
from vanet.training.backprop import TrainOptions, iterate, rmse
from vanet.training.teaching_data import DataConfig, make_data

JOINTS = tuple(VirtualPoint(k) for k in range(1, 8))  # joints 2..7 and the flange
POINTS = JOINTS + (VirtualPoint.midpoint(3), VirtualPoint(7, 0.3), VirtualPoint(1, 0.25))


@pytest.fixture(scope="module")
def iiwa() -> ChainArm:
    """The shipped 7-DOF arm, through its config."""
    return load_config(CONFIGS / "arms" / "iiwa14.yaml", ArmConfig).build()


def reference_point(theta: np.ndarray, p: VirtualPoint) -> np.ndarray:
    """Point at fraction ``at`` from joint k's origin to joint k+1's (the flange after joint 7)."""
    poses, flange = reference_frames(theta)
    start = poses[p.link - 1][:3, 3]
    stop = flange if p.link == 7 else poses[p.link][:3, 3]
    return start + p.at * (stop - start)


def reference_jacobian(theta: np.ndarray, p: VirtualPoint) -> np.ndarray:
    """Geometric Jacobian of a point: column j is ω_j × (x − o_j) for the joints that move it."""
    poses, _ = reference_frames(theta)
    x = reference_point(theta, p)
    jac = np.zeros((3, 7))
    for j in range(p.link):
        omega = poses[j][:3, :3] @ np.array(AXES[j], dtype=float)
        jac[:, j] = np.cross(omega, x - poses[j][:3, 3])
    return jac


def test_urdf_has_the_published_parameters(iiwa):
    zero = torch.zeros(1, 7, dtype=torch.float64)
    stretched = iiwa.points(zero, JOINTS)[0]
    heights = torch.tensor([0.36, 0.5645, 0.78, 0.9645, 1.18, 1.261, 1.306], dtype=torch.float64)
    expected = torch.zeros(7, 3, dtype=torch.float64)
    expected[:, 2] = heights
    torch.testing.assert_close(stretched, expected, rtol=0, atol=1e-12)  # decimal data, exact
    limits = [[-math.radians(d), math.radians(d)] for d in LIMITS_DEG]
    limits = torch.tensor(limits, dtype=torch.float64)
    torch.testing.assert_close(iiwa.limits(), limits, rtol=0, atol=1e-12)  # 17 digits in the URDF
    assert iiwa.task_dim == 3 and iiwa.n_joints == 7 and not iiwa.planar
    # the published link offsets: base->shoulder 0.36, shoulder->elbow 0.42, elbow->wrist 0.40,
    # wrist->flange 0.126 [m] (shoulder = joint 2, elbow = joint 4, wrist = joint 6)
    z = stretched[[0, 2, 4, 6], 2]
    offsets = torch.cat((z[:1], z.diff()))
    expected = torch.tensor([0.36, 0.42, 0.40, 0.126], dtype=torch.float64)
    torch.testing.assert_close(offsets, expected, rtol=0, atol=1e-12)  # sums of decimals


def test_fk_equals_product_of_urdf_transforms(iiwa, gen):
    theta = within_limits(gen, 16)
    x = iiwa.points(theta, POINTS)
    ref = np.stack([[reference_point(t, p) for p in POINTS] for t in theta.numpy()])
    torch.testing.assert_close(x, torch.from_numpy(ref), rtol=0, atol=1e-9)  # the bar


def test_jacobian_equals_geometric_jacobian(iiwa, gen):
    theta = within_limits(gen, 8)
    jac = iiwa.jacobian(theta, POINTS)
    ref = np.stack([[reference_jacobian(t, p) for p in POINTS] for t in theta.numpy()])
    torch.testing.assert_close(jac, torch.from_numpy(ref), rtol=0, atol=1e-9)  # the bar


def test_structure_holds_the_urdf_offsets(iiwa):
    s = iiwa.structure()
    torch.testing.assert_close(s.axes, torch.tensor(AXES, dtype=torch.float64), rtol=0, atol=0)
    offsets = torch.zeros(8, 3, dtype=torch.float64)
    offsets[:, 2] = torch.tensor([*Z_OFFSETS, FLANGE], dtype=torch.float64)
    torch.testing.assert_close(s.offsets, offsets, rtol=0, atol=1e-15)  # read in float64
    eye = torch.eye(3, dtype=torch.float64).expand(8, 3, 3)
    torch.testing.assert_close(s.rotations, eye, rtol=0, atol=1e-15)  # rpy = 0, through a solve


def test_spatial_network_is_registered_and_exact(iiwa, gen):
    assert NETWORKS["spatial"] is SpatialNetwork
    net = SpatialNetwork.exact(iiwa, POINTS)
    theta = within_limits(gen, 32)
    # the same products of rotations in another order: float64 rounding of ~1 m, seen ~1e-16
    torch.testing.assert_close(net(theta), iiwa.points(theta, POINTS), rtol=0, atol=1e-12)
    lengths = net.learned_link_lengths()
    torch.testing.assert_close(lengths, iiwa.lengths(), rtol=0, atol=1e-15)  # the same norms
    # the generation mode differentiates the network with respect to θ
    jac = torch.autograd.functional.jacobian(lambda t: net(t[None])[0], theta[0])
    ref = iiwa.jacobian(theta[:1], POINTS)[0]
    torch.testing.assert_close(jac, ref, rtol=0, atol=1e-12)  # both exact up to rounding
    sub = net.select([2, 0])
    assert sub.offsets is net.offsets and sub.points == (POINTS[2], POINTS[0])
    torch.testing.assert_close(sub(theta), net(theta)[:, [2, 0]], rtol=0, atol=0)  # same ops


def test_spatial_network_refuses_what_it_cannot_model(iiwa):
    with pytest.raises(ArmError, match="spatial ChainArm"):
        SpatialNetwork(ChainArm.from_urdf("planar5.urdf", planar=True), JOINTS[:5])
    with pytest.raises(ArmError, match=r"shape \(7, 3\)"):
        SpatialNetwork(iiwa, JOINTS, offsets=torch.zeros(6, 3, dtype=torch.float64))
    with pytest.raises(ArmError, match="outside the 7-link chain"):
        SpatialNetwork(iiwa, [VirtualPoint(8)])


def test_trained_spatial_network_recovers_the_link_offsets(iiwa):
    data, validation = make_data(
        DataConfig(sampling="random", samples=512, validation=256), iiwa, JOINTS
    )
    settings = TrainOptions(lr=1e-3, batch_size=32, momentum=0.9)  # per-pattern SGD
    gen = torch.Generator().manual_seed(0)
    net = SpatialNetwork(iiwa, JOINTS, generator=gen)  # offsets uniform in [0, 1), as Fig. 5's
    before = rmse(net, validation).max()
    optimizer = torch.optim.SGD(net.parameters(), lr=settings.lr, momentum=settings.momentum)
    for _ in range(12):
        iterate(net, optimizer, data, settings, gen)
    error = (net.learned_offsets() - iiwa.structure().offsets[1:]).abs().max()
    assert error < 1e-3  # the bar; E_v is a quadratic in the offsets, seen 5e-5 m
    assert rmse(net, validation).max() < 1e-3 * before  # and the kinematics with them


def test_offsets_along_a_joint_axis_are_seen_only_by_that_joint(iiwa, gen):
    """Why training needs every joint as a point: moving joint 3's origin along its own axis
    (o_2 and o_3 shifted by ±c along z) changes joint 3's position and no point beyond it."""
    true = iiwa.structure().offsets[1:]
    shift = torch.zeros(7, 3, dtype=torch.float64)
    shift[1, 2], shift[2, 2] = 0.05, -0.05  # o_2: joint 2 -> 3, o_3: joint 3 -> 4, both along z
    theta = within_limits(gen, 16)
    a = SpatialNetwork(iiwa, JOINTS, offsets=true)(theta)
    b = SpatialNetwork(iiwa, JOINTS, offsets=true + shift)(theta)
    # float64 rounding of ~1 m positions: 1e-12 is far below the 5 cm shift
    torch.testing.assert_close(b[:, 2:], a[:, 2:], rtol=0, atol=1e-12)  # joint 4 .. flange
    assert ((b[:, 1] - a[:, 1]).norm(dim=-1) - 0.05).abs().max() < 1e-12  # joint 3 moved 5 cm


READY = torch.tensor([0.0, 0.5, 0.0, -1.2, 0.0, 0.8, 0.0], dtype=torch.float64)  # θ(0) [rad]
EE, ELBOW, WRIST = VirtualPoint(7), VirtualPoint.joint(4), VirtualPoint.joint(6)


def generate(arm, points, planners, theta0, fixed=None, lambda0=10.0):
    """The generation mode on the exact network, stopping at 1 mm."""
    net = ExactNetwork(arm, points)
    solver = SolverConfig(tol=1e-3, lambda0=lambda0)
    return Generator.from_network(net, planners, arm.limits(), solver, fixed).run(theta0)


def limits_held(arm, traj) -> bool:
    """(25) at every accepted step of every element."""
    lo, hi = arm.limits().unbind(-1)
    return bool(((traj.theta >= lo) & (traj.theta <= hi)).all())


def test_generation_reaches_random_goals_within_1mm_with_limits_held(iiwa, gen):
    goals = iiwa.points(within_limits(gen, 8), [EE])[:, 0]
    planner = GoalPlanner(goals, schedule="inverse-distance")
    # λ(0) = 100: with 10, goals within ~3 cm of full stretch stop 1-40 mm short, where the
    # posture term of V (9) balances the weak pull of a nearly stretched arm (docs/spatial.md).
    traj = generate(iiwa, [EE], [planner], READY.expand(8, 7), lambda0=100.0)
    assert traj.status == (Status.CONVERGED,) * 8
    reached = iiwa.points(traj.theta[:, -1], [EE])[:, 0]
    assert (reached - goals).norm(dim=-1).max() <= 1e-3  # the 1 mm, by the arm's own FK
    assert limits_held(iiwa, traj)


def test_elbow_virtual_point_places_the_elbow_as_asked(iiwa):
    """The elbow swivels about the shoulder-wrist line with the flange held: ask for ±0.6 rad."""
    ref = torch.tensor([[0.4, 0.8, 0.0, -1.3, 0.0, 0.6, 0.0]], dtype=torch.float64)
    elbow, wrist, goal = iiwa.points(ref, [ELBOW, WRIST, EE])[0]
    shoulder = torch.tensor([0.0, 0.0, 0.36], dtype=torch.float64)
    axis = (wrist - shoulder) / (wrist - shoulder).norm()
    turn = axis_rotation(axis, torch.tensor([0.6, -0.6], dtype=torch.float64))
    asked = shoulder + turn @ (elbow - shoulder)  # (2, 3), on the elbow's circle: reachable
    planners = [
        GoalPlanner(asked, schedule="inverse-distance"),
        GoalPlanner(goal.expand(2, 3), schedule="inverse-distance"),
    ]
    traj = generate(iiwa, [ELBOW, EE], planners, READY.expand(2, 7))
    alone = generate(
        iiwa, [EE], [GoalPlanner(goal[None], schedule="inverse-distance")], READY[None]
    )
    assert traj.status == (Status.CONVERGED,) * 2 and alone.status == (Status.CONVERGED,)
    final = iiwa.points(traj.theta[:, -1], [ELBOW, EE])
    assert (final[:, 1] - goal).norm(dim=-1).max() <= 1e-3  # the flange reaches G in both
    assert (final[:, 0] - asked).norm(dim=-1).max() <= 1e-3  # and each elbow where asked
    assert (final[0, 0] - final[1, 0]).norm() > 0.2  # 2 r sin 0.6 = 0.28 m apart
    free_elbow = iiwa.points(alone.theta[:, -1], [ELBOW])[0, 0]
    assert (free_elbow - asked).norm(dim=-1).min() > 0.05  # without the point it ends elsewhere
    assert limits_held(iiwa, traj)


def test_fixed_joint_never_moves_on_the_7dof_arm(iiwa):
    """(26) with joint 1 failed: the other six joints still reach a goal in its plane."""
    target = READY + torch.tensor([0.0, 0.4, 0.3, 0.5, -0.2, -0.3, 0.0], dtype=torch.float64)
    goal = iiwa.points(target[None], [EE])[:, 0]
    fixed = torch.zeros(7, dtype=torch.bool)
    fixed[0] = True
    traj = generate(
        iiwa, [EE], [GoalPlanner(goal, schedule="inverse-distance")], READY[None], fixed
    )
    assert traj.status == (Status.CONVERGED,)
    assert (traj.theta[0, :, 0] == READY[0]).all()  # clamped exactly
    assert (iiwa.points(traj.theta[:, -1], [EE])[0, 0] - goal[0]).norm() <= 1e-3


def test_generate_command_on_the_iiwa_config(tmp_path, capsys):
    """`vanet generate configs/iiwa14_generate.yaml`: the flange at G with the elbow kept up."""
    assert (
        main(
            [
                "generate",
                str(CONFIGS / "iiwa14_generate.yaml"),
                "--out",
                str(tmp_path / "r"),
                "--quiet",
            ]
        )
        == 0
    )
    assert "[0] converged" in capsys.readouterr().out
    with np.load(tmp_path / "r" / "trajectory.npz") as run:
        final, targets = run["points"][0, -1], run["targets"][0, -1]  # (n, 3): elbow, flange
    assert np.linalg.norm(final - targets, axis=-1).max() <= 1e-3  # both within 1 mm
    assert (tmp_path / "r" / "stick_figure.png").is_file()
