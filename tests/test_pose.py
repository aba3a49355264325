"""Pose task coordinates on the iiwa14: the orientation error, its Jacobian, δ, and a pose reached."""

from __future__ import annotations

import math

import numpy as np
import pytest
import torch
from conftest import CONFIGS
from iiwa_reference import benchmark_goals, reference_frames, within_limits
from scipy.spatial.transform import Rotation

from vanet.app.config import load_config
from vanet.app.recipes.generate_recipe import GenerateConfig, build
from vanet.arms import rotations as so3
from vanet.arms.chain import ChainArm
from vanet.arms.virtual import VirtualPoint
from vanet.errors import ArgumentError, ArmError, ConfigError
from vanet.generation import Generator, SolverConfig, Status
from vanet.generation.pose import PoseGroup, pose_distance, pose_error, pose_residual
from vanet.generation.pose_solve import PoseRetry, pose_goals, solve_poses
from vanet.planning.pose_planner import PosePlanner

F64 = torch.float64
EE, ELBOW, WRIST = VirtualPoint(7), VirtualPoint.joint(4), VirtualPoint.joint(6)
POINTS = (EE, ELBOW, WRIST, VirtualPoint(5, 0.5), VirtualPoint(1, 0.3))
READY = torch.tensor([0.0, 0.5, 0.0, -1.2, 0.0, 0.8, 0.0], dtype=F64)


def test_pose_coordinates_equal_the_urdf_product(iiwa_pose, gen):
    theta = within_limits(gen, 8)
    x = iiwa_pose.points(theta, (EE, ELBOW))
    assert x.shape == (8, 2, 6) and iiwa_pose.task_dim == 6 and iiwa_pose.frame_dim == 6
    for b, t in enumerate(theta.numpy()):
        poses, flange = reference_frames(t)
        # the flange frame is joint 7's (rpy = 0), the elbow lies on link 3 (joint 3's frame)
        for k, (pos, rot) in enumerate(
            ((flange, poses[6][:3, :3]), (poses[3][:3, 3], poses[2][:3, :3]))
        ):
            ref = np.concatenate((pos, Rotation.from_matrix(rot).as_rotvec()))
            # scipy's rotvec vs vanet's log of the same matrix, and two float64 FK products
            np.testing.assert_allclose(x[b, k].numpy(), ref, rtol=0, atol=1e-9)


def test_pose_jacobian_equals_autograd_and_central_differences(iiwa_pose, gen):
    theta = within_limits(gen, 4, margin=0.1)
    jac = iiwa_pose.jacobian(theta, POINTS)  # closed form
    auto = torch.autograd.functional.jacobian(lambda t: iiwa_pose.points(t, POINTS).sum(0), theta)
    # closed form vs autograd through the FK and the log: float64 rounding of ~1 m terms
    torch.testing.assert_close(jac, auto.permute(2, 0, 1, 3), rtol=0, atol=1e-12)
    h = 1e-6
    for j in range(7):
        step = torch.zeros(7, dtype=F64)
        step[j] = h
        diff = (iiwa_pose.points(theta + step, POINTS) - iiwa_pose.points(theta - step, POINTS)) / (
            2 * h
        )
        # central differences: truncation h²|X'''| ~ 1e-12, rounding 1e-16/h ~ 1e-10
        torch.testing.assert_close(jac[..., j], diff, rtol=0, atol=1e-8)


def test_angular_rows_of_the_geometric_jacobian_move_the_frame(iiwa_pose, gen):
    """Ṙ = [J_ω θ̇]× R: the angular rows against the difference of the frames' rotations."""
    theta = within_limits(gen, 3, margin=0.1)
    geo = iiwa_pose.geometric_jacobian(theta, POINTS)
    h = 1e-6
    for j in range(7):
        step = torch.zeros(7, dtype=F64)
        step[j] = h
        r_plus, r_minus = (
            iiwa_pose.frames(theta + step, POINTS)[1],
            iiwa_pose.frames(theta - step, POINTS)[1],
        )
        omega = so3.vee((r_plus - r_minus) / (2 * h) @ iiwa_pose.frames(theta, POINTS)[1].mT)
        torch.testing.assert_close(geo[..., 3:, j], omega, rtol=0, atol=1e-8)  # as above


def test_pose_error_is_the_relative_rotation_not_a_difference(iiwa_pose, gen):
    theta = within_limits(gen, 16)
    x, target = iiwa_pose.points(theta, [EE]), iiwa_pose.points(theta.flip(0), [EE])
    e = pose_error(x, target)
    r, r_t = so3.exp(x[..., 3:]), so3.exp(target[..., 3:])
    ref = Rotation.from_matrix((r.mT @ r_t).reshape(-1, 3, 3).numpy()).as_rotvec()
    torch.testing.assert_close(e[..., 3:].reshape(-1, 3), torch.from_numpy(ref), rtol=0, atol=1e-12)
    torch.testing.assert_close(e[..., :3], target[..., :3] - x[..., :3], rtol=0, atol=0)
    # the same rotation written with the other rotation vector φ (1 - 2π/|φ|) has the same error
    phi = x[..., 3:]
    other = torch.cat((x[..., :3], phi * (1 - 2 * math.pi / phi.norm(dim=-1, keepdim=True))), -1)
    torch.testing.assert_close(pose_error(other, target), e, rtol=0, atol=1e-12)
    dist, ang = pose_distance(x, target)
    torch.testing.assert_close(ang, so3.angle(r.mT @ r_t), rtol=0, atol=1e-12)
    assert (ang <= math.pi).all() and (pose_error(x, x).abs().max() < 1e-14)


def test_residual_jacobian_and_delta_equal_autograd_and_differences(iiwa_pose, gen):
    """J̃ = −∂e/∂θ and δ = J̃ᵀ W e = −∂E/∂θ for E = ½ eᵀ W e (the issue's units: N/m, N·m/rad)."""
    theta = within_limits(gen, 4, margin=0.1)
    target = iiwa_pose.points(within_limits(gen, 4), POINTS)
    e, jt = pose_residual(
        iiwa_pose.points(theta, POINTS), target, iiwa_pose.jacobian(theta, POINTS)
    )

    def error(t):
        return pose_error(iiwa_pose.points(t, POINTS), target)

    auto = torch.autograd.functional.jacobian(lambda t: error(t).sum(0), theta).permute(2, 0, 1, 3)
    torch.testing.assert_close(jt, -auto, rtol=0, atol=1e-11)  # closed form vs autograd, rounding
    h = 1e-6
    for j in range(7):
        step = torch.zeros(7, dtype=F64)
        step[j] = h
        diff = (error(theta + step) - error(theta - step)) / (2 * h)
        torch.testing.assert_close(-jt[..., j], diff, rtol=0, atol=1e-8)  # as for the coordinates
    w = torch.tensor([2.0, 1.0, 0.5, 0.3, 0.2, 0.1], dtype=F64)
    delta = torch.einsum("bnlm,bnl->bm", jt, w * e)

    def energy(t):
        err = error(t)
        return 0.5 * (w * err * err).sum()

    grad = torch.autograd.functional.jacobian(energy, theta)
    torch.testing.assert_close(delta, -grad, rtol=0, atol=1e-11)


def test_pose_group_hands_the_flow_the_pose_error_and_its_gradient(iiwa_pose, gen):
    """PoseGroup: closed-form pose coordinates, and the flow's sums of the pose error (7), (12).

    δ = Σ_k J̃ᵀ W e must be −∂E/∂θ of E = Σ_k ½ eᵀ W e with e = pose_error(FK(θ), X*), by autograd
    through the arm's FK (not through the group), for per-element target orientations.
    """
    theta, goal = within_limits(gen, 5, margin=0.1), within_limits(gen, 5)
    points = (ELBOW, EE)
    targets = iiwa_pose.points(goal, points)  # (5, 2, 6): a pose per element and point
    weights = torch.tensor(
        [[0.3, 0.3, 0.3, 0.0, 0.0, 0.0], [1.0, 1.0, 1.0, 0.1, 0.2, 0.3]], dtype=F64
    )
    weights = weights.expand(5, 2, 6)
    planners = [PosePlanner(targets[:, k], weight=(1.0, 1.0)) for k in range(2)]
    group = PoseGroup(iiwa_pose, points, planners)
    kin = group.kinematics(theta)
    torch.testing.assert_close(kin.points, iiwa_pose.points(theta, points), rtol=0, atol=1e-15)
    torch.testing.assert_close(kin.jacobian, iiwa_pose.jacobian(theta, points), rtol=0, atol=1e-13)
    lam = torch.tensor([[2.0, 5.0]], dtype=F64).expand(5, 2)
    sums = group.contribution(kin, lam, targets, weights).sums
    m = iiwa_pose.n_joints

    def energy(th, scale):
        e = pose_error(iiwa_pose.points(th, points), targets)
        return (scale * 0.5 * (weights * e**2).sum(-1)).sum()

    for col, scale in ((0, lam), (m, torch.ones_like(lam))):
        grad = torch.autograd.functional.jacobian(lambda th, sc=scale: energy(th, sc), theta)
        torch.testing.assert_close(sums[:, col : col + m], -grad, rtol=0, atol=1e-11)
    e = pose_error(iiwa_pose.points(theta, points), targets)
    torch.testing.assert_close(
        sums[:, 2 * m], 0.5 * (weights * e**2).sum((-1, -2)), rtol=1e-12, atol=0
    )


def test_pose_group_and_planner_refuse_bad_input(iiwa_pose):
    planner = PosePlanner(torch.zeros(6), weight=(1.0, 0.1))
    with pytest.raises(ArmError, match="spatial ChainArm with pose coordinates"):
        PoseGroup(ChainArm.from_urdf("planar5.urdf", planar=True), [VirtualPoint(5)], [planner])
    with pytest.raises(ArgumentError, match="weight: expected 2 or 6 values"):
        PosePlanner(torch.zeros(6), weight=(1.0, 2.0, 3.0))
    with pytest.raises(ArgumentError, match="schedule: must be constant or inverse-distance"):
        PosePlanner(torch.zeros(6), schedule="linear")
    with pytest.raises(ArmError, match="6 values"):
        pose_error(torch.zeros(3), torch.zeros(3))


def test_pose_planner_divides_each_part_by_its_own_distance():
    goal = torch.tensor([0.1, 0.2, 0.3, 0.0, 0.0, 0.0], dtype=F64)
    x = torch.tensor([[0.1, 0.2, 0.7, 0.0, 0.0, 0.5]], dtype=F64)  # 0.4 m and 0.5 rad away
    plan = PosePlanner(goal, weight=(2.0, 0.3)).plan(x, torch.zeros(1, dtype=F64))
    expected = torch.tensor([[5.0, 5.0, 5.0, 0.6, 0.6, 0.6]], dtype=F64)  # 2/0.4, 0.3/0.5
    torch.testing.assert_close(plan.weight, expected, rtol=1e-15, atol=0)
    torch.testing.assert_close(plan.target, goal.expand(1, 6), rtol=0, atol=0)


def test_generation_reaches_a_pose_per_element_with_limits_held_and_v_decreasing(iiwa_pose):
    """PoseGroup in the generator: two elements, each its own target pose (42° and 89° away)."""
    goal_theta = torch.tensor(
        [[0.6, 0.9, -0.4, -1.1, 0.7, 1.0, -0.5], [-0.5, 0.4, 0.6, -1.6, -0.8, 0.3, 1.2]], dtype=F64
    )
    p, r = iiwa_pose.frames(goal_theta, [EE])
    target = torch.cat((p[:, 0], so3.log(r[:, 0])), -1)  # (2, 6)
    # W: 1 N/m on the position and 0.1 N·m/rad on the orientation, both divided by their own
    # distance (Fig. 8's schedule); λ(0) = 100 as on the iiwa's position goals (docs/spatial.md)
    group = PoseGroup(iiwa_pose, [EE], [PosePlanner(target, weight=(1.0, 0.1))])
    solver = SolverConfig(tol=1e-3, lambda0=100.0)
    traj = Generator([group], iiwa_pose.limits(), solver).run(READY.expand(2, -1))
    assert traj.status == (Status.CONVERGED,) * 2
    reached_p, reached_r = iiwa_pose.frames(traj.theta[:, -1], [EE])
    assert float((reached_p[:, 0] - p[:, 0]).norm(dim=-1).max()) <= 1e-3  # 1 mm, by the arm's FK
    angle = so3.angle(reached_r[:, 0].mT @ r[:, 0])
    assert math.degrees(float(angle.max())) <= 1.0  # and 1°
    lo, hi = iiwa_pose.limits().unbind(-1)
    assert ((traj.theta >= lo) & (traj.theta <= hi)).all()  # (25) at every step
    # V (9) recomputed from the arm's own FK and the pose error in base coordinates (not from
    # the flow): each accepted step lowers it at the step's plan (W is replanned between steps)
    for b in range(2):
        x = iiwa_pose.points(traj.theta[b], [EE])[:, 0]  # (T, 6)
        e = pose_error(x, target[b])
        d = traj.theta[b, 0] - traj.theta[b]
        for i in range(int(traj.steps[b])):
            w, lam = traj.weights[b, i, 0], traj.lam[b, i, 0]
            v_now = lam * 0.5 * (w * e[i] ** 2).sum() + 0.5 * d[i] @ d[i]
            lam_next = traj.lam[b, i + 1, 0]
            v_next = lam_next * 0.5 * (w * e[i + 1] ** 2).sum() + 0.5 * d[i + 1] @ d[i + 1]
            assert v_next <= v_now


@pytest.mark.slow
def test_solve_poses_retries_from_theta0_and_keeps_the_better_answer(iiwa_pose):
    """The retry (vanet.generation.pose_solve): same θ(0), stronger pull, the better answer kept.

    Goals 266, 545 and 754 of the benchmark: the first motion reaches 266; it leaves 545 at a
    joint limit 33° from its orientation, and the retry reaches it; it leaves 754 2.1° short,
    and the retry is worse (a trap at a joint limit, q = 6.5), so the first answer must stay.
    """
    p, r = benchmark_goals(iiwa_pose, [266, 545, 754])
    retry = PoseRetry()
    sol = solve_poses(iiwa_pose, pose_goals(p, r), READY, retry=retry)
    # every kept motion starts at the robot's posture θ(0) and holds the limits at every step
    # (θ(0) goes through the output function (24) and back: float64 rounding of ~1 rad)
    torch.testing.assert_close(sol.trajectory.theta[:, 0], READY.expand(3, -1), rtol=0, atol=1e-12)
    lo, hi = iiwa_pose.limits().unbind(-1)
    assert ((sol.trajectory.theta >= lo) & (sol.trajectory.theta <= hi)).all()

    def measure(theta, which=slice(None)):  # the success measure by the arm's own FK
        fp, fr = iiwa_pose.frames(theta, [EE])
        return retry.measure((fp[:, 0] - p[which]).norm(dim=-1), so3.angle(fr[:, 0].mT @ r[which]))

    q_kept, q_first = measure(sol.theta), measure(sol.first.final("theta"))
    assert bool(torch.equal(sol.retried, q_first > 1))  # exactly the misses are retried
    assert sol.retry is not None and bool(sol.retried.any())
    idx = sol.retried.nonzero()[:, 0]
    q_retry = measure(sol.retry.final("theta"), idx)
    # the better of the two by the measure (float64 FK of the same postures: 1e-9 of q ~ 1)
    best = torch.minimum(q_first[idx], q_retry)
    torch.testing.assert_close(q_kept[idx], best, rtol=0, atol=1e-9)
    assert bool(torch.equal(sol.kept[idx], q_retry < q_first[idx]))
    assert bool(torch.equal(sol.success, q_kept <= 1))
    # both branches are exercised: one retry answer kept, one rejected (goals chosen for it)
    assert bool(sol.kept.any()) and bool((sol.retried & ~sol.kept).any())
    assert bool(sol.success[0]) and not bool(sol.retried[0])
    assert int(sol.trajectory.steps[0]) == int(sol.first.steps[0])  # 266: the first answer


def test_solve_poses_without_retry_and_bad_retry(iiwa_pose):
    p, r = benchmark_goals(iiwa_pose, [266])
    sol = solve_poses(iiwa_pose, pose_goals(p, r), READY, retry=None)
    assert sol.retry is None and not bool(sol.retried.any()) and bool(sol.success.all())
    with pytest.raises(ConfigError, match="retry.factor"):
        solve_poses(iiwa_pose, pose_goals(p, r), READY, retry=PoseRetry(factor=0.5))


def reference_residual(points, targets, jacobian):
    """(e, J̃) by the formulas as they were before the rewrite for speed (no kept values)."""
    phi, phi_t = points[..., 3:], targets[..., 3:]
    e_r = so3.log(so3.exp(phi).mT @ so3.exp(phi_t))
    body = so3.right_jacobian(phi) @ jacobian[..., 3:, :]
    turn = so3.left_jacobian_inverse(e_r) @ body
    e = torch.cat((targets[..., :3] - points[..., :3], e_r), -1)
    return e, torch.cat((jacobian[..., :3, :], turn), -2)


def test_residual_and_its_kept_answers_give_the_earlier_numbers(iiwa_pose, gen):
    """The group's residual, recalled or computed, equals the earlier formulas' (to 1e-12).

    It follows the generator's pattern: the residual at a proposal, then at the accepted
    elements' proposal and the others' previous state with a fresh copy of the same targets; then
    a compacted batch, a new goal and a new state, which must be computed, not recalled.
    """
    theta, step = within_limits(gen, 6, margin=0.2), 0.05 * torch.randn(6, 7, generator=gen)
    targets = iiwa_pose.points(within_limits(gen, 6), [EE, WRIST])
    group = PoseGroup(iiwa_pose, [EE, WRIST], [PosePlanner(targets[:, k]) for k in range(2)])

    def check(kin, tg):
        ref = reference_residual(kin.points, tg, kin.jacobian)
        for got, want in zip(group.residual(kin, tg), ref):
            torch.testing.assert_close(got, want, rtol=0, atol=1e-12)  # the same arithmetic

    old = group.kinematics(theta)
    check(old, targets)
    new = group.kinematics(theta + step.to(F64))
    check(new, targets)
    ok = torch.tensor([True, False, True, True, False, False])
    merged = type(old)(
        torch.where(ok[:, None, None], new.points, old.points),
        torch.where(ok[:, None, None, None], new.jacobian, old.jacobian),
    )
    check(merged, targets.clone())
    keep = torch.tensor([0, 2, 5])
    check(type(old)(*(t.index_select(0, keep) for t in merged)), targets[keep])
    moved = targets.clone()
    moved[:, :, 3:] = iiwa_pose.points(within_limits(gen, 6), [EE, WRIST])[..., 3:]
    check(merged, moved)  # another goal orientation: R* computed again
    check(group.kinematics(theta - step.to(F64)), moved)
    e, jt = pose_residual(merged.points, moved, merged.jacobian)
    ref = reference_residual(merged.points, moved, merged.jacobian)
    torch.testing.assert_close(e, ref[0], rtol=0, atol=1e-12)
    torch.testing.assert_close(jt, ref[1], rtol=0, atol=1e-12)


class RecomputingPoseGroup(PoseGroup):
    """A PoseGroup that computes every residual afresh (nothing kept)."""

    def residual(self, kin, targets):
        return pose_residual(kin.points, targets, kin.jacobian)


def test_kept_residuals_leave_the_motion_unchanged(iiwa_pose):
    """The generator's motion with recalled residuals equals the one that recomputes them.

    Every recalled answer is one computed from the same numbers, so the motions agree exactly
    (compared to 1e-12 on θ, V and the points at every recorded step).
    """
    p, r = benchmark_goals(iiwa_pose, [0, 1, 123])
    goals = pose_goals(p, r)
    solver = SolverConfig(tol=1e-3, lambda0=100.0, max_steps=60)
    runs = []
    for cls in (PoseGroup, RecomputingPoseGroup):
        group = cls(iiwa_pose, [EE], [PosePlanner(goals, weight=(1.0, 0.1), min_distance=1e-4)])
        runs.append(Generator([group], iiwa_pose.limits(), solver).run(READY.expand(3, -1)))
    assert runs[0].status == runs[1].status
    assert torch.equal(runs[0].steps, runs[1].steps)
    for name in ("theta", "V", "points"):
        torch.testing.assert_close(
            getattr(runs[0], name), getattr(runs[1], name), rtol=0, atol=1e-12, equal_nan=True
        )


def test_the_shipped_pose_configs_hold_ends_where_its_elbow_moves_least(iiwa_pose):
    """configs/iiwa14_pose.yaml (the paper's weighted sum, beyond the paper's planar arms): the
    flange's pose goal takes 6 of the 7 joints, the elbow's hold (a preference) picks the swivel
    that is left. Its end is the best achievable to within the config's solver.tol (1 mm): the
    least elbow displacement of any posture at the goal pose within the limits (SLSQP, scipy,
    from θ(0), the posture vanet ended at and three random ones). Measured: 0.08 mm above it
    (0.01 mm at hold weight 1, 0.12 mm at 0.001: the posture term θ(0) − θ (4) alone nearly picks
    this swivel, so the priority composition, the recommendation for holds, is not needed here)."""
    from scipy.optimize import minimize

    cfg = load_config(CONFIGS / "iiwa14_pose.yaml", GenerateConfig)
    gen, theta0 = build(cfg)
    traj = gen.run(theta0)
    assert traj.status == (Status.CONVERGED,)
    elbow, flange = cfg.virtual_points()
    start = iiwa_pose.points(theta0.reshape(1, 7), [elbow])[0, 0, :3]
    goal = traj.final("targets")[0, 1]  # (p*, φ*): the flange's goal pose
    goal_r = Rotation.from_rotvec(goal[3:].numpy())

    def moved(th):
        x = iiwa_pose.points(torch.from_numpy(th)[None], [elbow])[0, 0, :3]
        return float((x - start).norm())

    def off_the_goal(th):  # the flange's position error [m] and rotation error [rad] (6,)
        x = iiwa_pose.points(torch.from_numpy(th)[None], [flange])[0, 0].numpy()
        rot = (goal_r.inv() * Rotation.from_rotvec(x[3:])).as_rotvec()
        return np.concatenate((x[:3] - goal[:3].numpy(), rot))

    lims = iiwa_pose.limits().numpy()
    rng = np.random.default_rng(0)
    starts = [theta0.reshape(7).numpy(), traj.final("theta")[0].numpy()]
    starts += [lims[:, 0] + (lims[:, 1] - lims[:, 0]) * rng.random(7) for _ in range(3)]
    best = math.inf
    for x0 in starts:
        res = minimize(
            lambda th: moved(th) ** 2, x0, method="SLSQP", bounds=lims,
            constraints=[{"type": "eq", "fun": off_the_goal}],
            options={"maxiter": 300, "ftol": 1e-12},
        )  # fmt: skip
        # an answer counts only at the goal pose: 1 µm and 1 µrad, far inside the 1 mm compared
        if np.abs(off_the_goal(res.x)).max() < 1e-6:
            best = min(best, moved(res.x))
    assert math.isfinite(best)
    assert moved(traj.final("theta")[0].numpy()) <= best + cfg.generation.solver.tol
