"""Trajectory-generation mode: eqs. (4)-(26) and the properties Sec. III-B derives."""

from __future__ import annotations

import math

import numpy as np
import pytest
import scipy.optimize
import torch
from conftest import CONFIGS
from generation_cases import (
    EE,
    GOAL,
    NINE,
    THETA0,
    assert_v_monotone_and_limits,
    generate,
    goal_planner,
    lyapunov,
)

from vanet.app.cli import main
from vanet.app.config import load_config
from vanet.app.recipes.generate_recipe import GenerateConfig, build
from vanet.arms import Link, PlanarArm
from vanet.arms.virtual import VirtualPoint
from vanet.errors import ArmError, ConfigError
from vanet.generation import (
    FIELDS,
    Generator,
    SolverConfig,
    Status,
    SubsystemGroup,
    Trajectory,
    output,
    output_inverse,
)
from vanet.generation.exchange import Exchange, InProcessExchange
from vanet.networks import ExactNetwork
from vanet.planning.fixed_targets import BasePlanner, GoalPlanner, HoldPlanner


def figure(name: str):
    """The run of configs/<name>.yaml and its arm."""
    cfg = load_config(CONFIGS / f"{name}.yaml", GenerateConfig)
    gen, theta0 = build(cfg)
    return cfg.arm.build(), cfg.virtual_points(), gen.run(theta0)


def lagrangian_pull(arm, points, theta, lam, targets, weights) -> torch.Tensor:
    """Δ^TΛ = Σ λ^k J^kᵀ W^k (X^k* - X^k) from the arm's analytic Jacobians (12)."""
    jac = arm.jacobian(theta[None], points)[0]  # (n, l, m)
    e = targets - arm.points(theta[None], points)[0]
    return torch.einsum("n,nlm,nl->m", lam, jac, weights * e)


# -- the output function (24) ------------------------------------------------------------------


def test_output_function_round_trip_and_limits():
    limits = torch.tensor([[-math.pi, math.pi], [-0.5, 1.0]], dtype=torch.float64)
    theta = torch.tensor([[0.3, 0.2], [-3.0, -0.49]], dtype=torch.float64)
    # asin/sin round trip in float64: a few ulps of the joint range.
    assert torch.allclose(output(output_inverse(theta, limits), limits), theta, atol=1e-14)
    th = output(torch.linspace(-50, 50, 1001, dtype=torch.float64)[:, None].expand(-1, 2), limits)
    assert (th >= limits[:, 0]).all() and (th <= limits[:, 1]).all()  # (25) for any u


def test_start_at_a_limit_is_refused_unless_fixed(planar5):
    theta0 = THETA0.clone()
    theta0[2] = math.pi
    with pytest.raises(ArmError, match=r"theta0\[0\]\[2\].*exactly at joint 3's limits"):
        generate(planar5, [EE], [goal_planner()], theta0)
    traj = generate(planar5, [EE], [goal_planner()], theta0, fixed=torch.tensor([0, 0, 1, 0, 0]))
    assert (traj.theta[0, :, 2] == math.pi).all()


# -- the derived gain: V decreases at the derived rate -----------------------------------------


@pytest.mark.parametrize("gain", ["quadratic", "linear"])
def test_measured_dv_ds_equals_the_derived_rate(gain):
    """dV/ds = -η/2 |Δ^TΛ|² (quadratic) or -η/2 |Δ^TΛ| (linear, (11) as printed).

    Central differences of V (from the arm's kinematics) along the flow direction at states with
    two subsystems, unequal λ^k, a joint near a tight limit and a fixed joint.
    """
    arm = PlanarArm([Link(0.4) for _ in range(3)] + [Link(0.4, limits=(-0.4, 0.4))] * 2)
    points = [VirtualPoint.joint(3), EE]
    planners = [goal_planner((0.1, 0.7)), HoldPlanner(weight=0.5)]
    solver = SolverConfig(gain=gain, eta=0.7)
    fixed = torch.tensor([0, 1, 0, 0, 0], dtype=torch.bool)
    gen = Generator.from_network(ExactNetwork(arm, points), planners, arm.limits(), solver, fixed)
    theta0 = torch.tensor([[0.3, 0.4, 0.5, 0.35, -0.2]], dtype=torch.float64)
    x0 = arm.points(theta0, points)
    for planner, x in zip(planners, x0[0]):
        planner.reset(x[None])
    limits = arm.limits()
    for theta, lam in (
        ([0.3, 0.4, 0.5, 0.35, -0.2], [3.0, 7.0]),  # s = 0: θ = θ(0)
        ([0.9, 0.4, 1.4, 0.39, 0.3], [12.0, 5.0]),  # joint 4 next to its limit 0.4
    ):
        theta = torch.tensor([theta], dtype=torch.float64)
        lam = torch.tensor([lam], dtype=torch.float64)
        x = arm.points(theta, points)
        plans = [pl.plan(x[:, k], torch.zeros(1)) for k, pl in enumerate(planners)]
        targets = torch.stack([p.target for p in plans], 1)
        weights = torch.stack([p.weight for p in plans], 1)
        y = torch.cat((output_inverse(theta, limits), lam), -1)
        free = (~fixed).double()
        ydot = gen.flow(y, gen.kinematics(y[:, :5]), theta0, free, [(targets, weights)]).ydot

        def v(z, targets=targets, weights=weights):
            theta = output(z[:, :5], limits)[0]
            return lyapunov(arm, points, theta0[0], theta, z[0, 5:], targets[0], weights[0])

        step = 1e-6 / float(ydot.abs().max())
        measured = (v(y + step * ydot) - v(y - step * ydot)) / (2 * step)
        pull = lagrangian_pull(arm, points, theta[0], lam[0], targets[0], weights[0]).norm()
        rate = pull**2 if gain == "quadratic" else pull
        # Central differences at a relative step of 1e-6: truncation ~1e-12, rounding ~1e-10.
        assert measured == pytest.approx(-0.5 * solver.eta * float(rate), rel=1e-6)


# -- the paper's figures -----------------------------------------------------------------------


@pytest.fixture(scope="module")
def fig8a():
    return figure("fig8a")


def test_fig8a_reaches_the_goal_rotating_every_joint(fig8a):
    arm, points, traj = fig8a
    assert traj.status == (Status.CONVERGED,)
    assert float(traj.error[0, -1]) < 1e-3  # the 1 mm (the run stops at tol = 0.1 mm)
    assert ((traj.theta[0, -1] - traj.theta[0, 0]).abs() > 0.05).all()  # "by rotating all joints"
    assert_v_monotone_and_limits(arm, points, traj)


def test_fig8b_the_third_joint_reaches_the_goal_too():
    arm, points, traj = figure("fig8b")
    assert traj.status == (Status.CONVERGED,)
    assert (traj.error[0] < 1e-3).all()  # joint 3 and the end-effector, 1 mm
    # Joint 3 and the end-effector at one point: links 3-5 close an equilateral triangle.
    assert traj.theta[0, -1, 3:].tolist() == pytest.approx([2 * math.pi / 3] * 2, abs=5e-3)
    assert_v_monotone_and_limits(arm, points, traj)


def test_fig8c_virtual_points_are_pulled_toward_the_goal(fig8a):
    arm, points, traj = figure("fig8c")
    assert traj.status == (Status.CONVERGED,)
    assert float(traj.error[0, -1]) < 1e-3
    moved = traj.points[0, -1, :9] - traj.points[0, 0, :9]
    toward = (moved * (torch.tensor(GOAL, dtype=torch.float64) - traj.points[0, 0, :9])).sum(-1)
    # They aim to stay, yet most of them (the outer ones, which the end-effector drags) move toward
    # G, and the whole set does on average.
    assert (toward > 0).sum() >= 6 and float(toward.sum()) > 0
    # ... and their error (7) ends lower than where Fig. 8(a) leaves the same points: they compete.
    free = arm.points(fig8a[2].theta[0, -1][None], NINE)[0] - traj.points[0, 0, :9]
    assert float((moved**2).sum()) < float((free**2).sum())
    assert_v_monotone_and_limits(arm, points, traj)


@pytest.mark.slow
def test_fig8d_virtual_points_end_nearer_the_base_than_in_fig8a(fig8a):
    arm, points, traj = figure("fig8d")
    assert traj.status == (Status.CONVERGED,)
    assert float(traj.error[0, -1]) < 1e-3
    plain = arm.points(fig8a[2].theta[0, -1][None], NINE)[0].norm(dim=-1)
    wound = traj.points[0, -1, :9].norm(dim=-1)
    # "all virtual end-points move toward it [the base]": the two points on link 1 keep their
    # distance; every other one ends nearer the base than without the pull (Fig. 8(a)) by more
    # than the 1 mm reach tolerance (the report's check, vanet.app.reproduce.thresholds.MOVE).
    assert torch.allclose(wound[:2], plain[:2], atol=1e-9)
    assert (wound[2:] < plain[2:] - 1e-3).all()
    assert_v_monotone_and_limits(arm, points, traj)


def test_fig9_reaches_the_goal_within_the_restricted_ranges(fig8a):
    arm, points, traj = figure("fig9")
    assert traj.status == (Status.CONVERGED,)
    assert float(traj.error[0, -1]) < 1e-3
    assert (traj.theta[0, :, 3].abs() <= math.pi / 6).all()
    assert (traj.theta[0, :, 4].abs() <= math.pi / 9).all()
    # Fig. 8(a) ends outside these ranges: the redundant joints found another posture.
    assert float(fig8a[2].theta[0, -1, 3]) > math.pi / 6
    assert_v_monotone_and_limits(arm, points, traj)


@pytest.mark.parametrize("integrator", ["heun", "rkf45", "euler", "ros34pw2"])
def test_every_integrator_reaches_the_goal_with_v_monotone(planar5, integrator):
    traj = generate(planar5, [EE], [goal_planner()], integrator=integrator)
    assert traj.status == (Status.CONVERGED,)
    assert float(traj.error[0, 0]) < 1e-4  # tol
    assert_v_monotone_and_limits(planar5, [EE], traj)


def test_fixed_joints_never_move_and_the_others_still_reach(planar5):
    fixed = torch.tensor([1, 0, 0, 1, 0], dtype=torch.bool)
    traj = generate(planar5, [EE], [goal_planner()], fixed=fixed)
    assert traj.status == (Status.CONVERGED,)
    # (26): u_j never changes, so θ_j stays exactly at its first value (θ(0) up to the asin/sin
    # round trip of u(0) = ḡ^{-1}(θ(0)), a few ulps).
    assert (traj.theta[0, :, fixed] == traj.theta[0, 0, fixed]).all()
    assert torch.allclose(traj.theta[0, 0, fixed], THETA0[fixed], rtol=0, atol=1e-15)
    assert_v_monotone_and_limits(planar5, [EE], traj)


# -- the kinematic meaning of the equilibrium (Sec. III-B) -------------------------------------


def minimum_norm_discrepancy(arm, theta0, eps: float, **solver) -> tuple[float, float]:
    """|dθ - J⁺ dX*| and |J⁺ dX*| for a goal eps [m] from the end-effector (16)."""
    x0 = arm.points(theta0[None], [EE])[0, 0]
    d_x = eps * torch.tensor([0.6, -0.8], dtype=torch.float64)
    traj = generate(
        arm, [EE], [goal_planner(tuple((x0 + d_x).tolist()))], theta0, tol=1e-10, **solver
    )
    assert traj.status == (Status.CONVERGED,)
    jac = arm.jacobian(theta0[None], [EE])[0, 0]
    return traj.theta[0, -1] - theta0, d_x, jac


def test_small_displacement_equilibrium_is_the_minimum_norm_solution(planar5):
    """(16): dθ = J⁺ dX* to first order, for a θ(0) with equal |θ_j| (uniform ḡ')."""
    errors = []
    for eps in (2e-3, 1e-3):
        d_theta, d_x, jac = minimum_norm_discrepancy(planar5, THETA0, eps)
        min_norm = torch.linalg.pinv(jac) @ d_x
        errors.append(float((d_theta - min_norm).norm()))
        # A first-order match leaves a relative error of order eps (measured 0.8 eps [1/m]).
        assert errors[-1] < 2.0 * eps * float(min_norm.norm())
    # ... and the discrepancy is second order: halving dX* quarters it.
    assert errors[0] / errors[1] == pytest.approx(4.0, rel=0.15)


def test_nonuniform_output_slopes_give_the_g_weighted_minimum_norm(planar5):
    """With unequal ḡ'_j the flow du/ds ∝ ḡ' p reaches dθ = G Jᵀ (J G Jᵀ)⁻¹ dX*, G = ḡ'² (16')."""
    theta0 = torch.tensor([0.3, 1.5, -0.5, 2.5, 0.1], dtype=torch.float64)
    slope = (
        0.5
        * (planar5.limits()[:, 1] - planar5.limits()[:, 0])
        * torch.cos(output_inverse(theta0[None], planar5.limits())[0])
    )
    for eps in (2e-3, 1e-3):
        d_theta, d_x, jac = minimum_norm_discrepancy(
            planar5, theta0, eps, integrator="heun", atol=1e-7
        )
        g = torch.diag(slope**2)
        weighted = g @ jac.T @ torch.linalg.solve(jac @ g @ jac.T, d_x)
        euclid = torch.linalg.pinv(jac) @ d_x
        # First order in eps again (measured 1.0 eps [1/m]); the Euclidean J⁺ dX* is 50% off.
        assert float((d_theta - weighted).norm()) < 2.0 * eps * float(weighted.norm())
        assert float((d_theta - euclid).norm()) > 0.3 * float(euclid.norm())


SETS = {
    # 4 points x 2 coordinates = 8 > 5 joints (Fig. 2(b)).
    "over-constrained": [VirtualPoint.joint(2), VirtualPoint.joint(3), VirtualPoint.joint(4), EE],
    # One joint between joint 5 and the end-effector: rank J_v = 3 < 4 (Fig. 2(c)).
    "singular": [VirtualPoint.joint(5), EE],
}


def least_squares_run(arm, points, d_x, weights, lambda0):
    x0 = arm.points(THETA0[None], points)[0]
    planners = [
        GoalPlanner(
            tuple((x0[k] + d_x[k]).tolist()),
            weight=tuple(weights[k].tolist()),
            schedule="constant",  # the least-squares point (19) of a constant W
        )
        for k in range(len(points))
    ]
    return generate(arm, points, planners, lambda0=lambda0, tol=1e-10)


@pytest.mark.parametrize("name", SETS)
def test_least_squares_equilibrium_matches_19(planar5, name):
    """Small displacement: a stationary point of V (p = Δ^TΛ + θ(0) - θ = 0), hence δ = -d/λ ≈ 0
    for large λ, and dθ = (19) = (W½ J_v)⁺ W½ dX* to first order."""
    points = SETS[name]
    rng = torch.Generator().manual_seed(3)
    n = len(points)
    weights = (0.1 + 0.9 * torch.rand(n, 1, generator=rng, dtype=torch.float64)).expand(n, 2)
    direction = torch.randn(n, 2, generator=rng, dtype=torch.float64)
    jac = planar5.jacobian(THETA0[None], points)[0].reshape(2 * n, 5)
    root = weights.reshape(-1).sqrt()
    errors = []
    for eps in (2e-3, 1e-3):
        d_x = eps * direction
        traj = least_squares_run(planar5, points, d_x, weights, lambda0=1e6)
        assert traj.status == (Status.STATIONARY,)
        theta = traj.theta[0, -1]
        d = THETA0 - theta
        x_star = traj.targets[0, -1]
        p = lagrangian_pull(planar5, points, theta, traj.lam[0, -1], x_star, weights) + d
        assert float(p.norm()) < 1e-4 * float(d.norm())  # V is stationary in θ
        delta0 = lagrangian_pull(
            planar5, points, THETA0, torch.ones(n, dtype=torch.float64), x_star, weights
        )
        delta = lagrangian_pull(
            planar5, points, theta, torch.ones(n, dtype=torch.float64), x_star, weights
        )
        assert float(delta.norm()) < 1e-5 * float(delta0.norm())  # δ ≈ 0 (it is -d/λ, λ = 1e6)
        ls = torch.linalg.pinv(root[:, None] * jac, rtol=1e-10) @ (root * d_x.reshape(-1))
        errors.append(float((-d - ls).norm()))
        # First order: relative error of order eps (measured 36 eps and 6 eps [1/m]).
        assert errors[-1] < 100.0 * eps * float(ls.norm())
    assert errors[0] / errors[1] == pytest.approx(4.0, rel=0.2)  # second-order discrepancy


@pytest.mark.parametrize("name", SETS)
def test_least_squares_error_matches_scipy_from_the_same_start(planar5, name):
    points = SETS[name]
    n = len(points)
    rng = torch.Generator().manual_seed(5)
    weights = (0.1 + 0.9 * torch.rand(n, 1, generator=rng, dtype=torch.float64)).expand(n, 2)
    d_x = 0.1 * torch.randn(n, 2, generator=rng, dtype=torch.float64)  # 10 cm: not small
    traj = least_squares_run(planar5, points, d_x, weights, lambda0=1e6)
    assert traj.status == (Status.STATIONARY,)
    targets = traj.targets[0, -1]

    def weighted_error(t):
        e = targets - planar5.points(torch.as_tensor(t)[None], points)[0]
        return float(0.5 * (weights * e * e).sum())

    def gradient(t):
        theta = torch.as_tensor(t)
        return -lagrangian_pull(
            planar5, points, theta, torch.ones(n, dtype=torch.float64), targets, weights
        ).numpy()

    ref = scipy.optimize.minimize(
        weighted_error, THETA0.numpy(), jac=gradient, method="BFGS", options={"gtol": 1e-12}
    )
    e_gen = weighted_error(traj.theta[0, -1])
    # The equilibrium is the Tikhonov point of parameter 1/λ: E exceeds the least-squares minimum
    # by O(|dθ|² / λ) (here ~1e-6 relative with λ = 1e6); both start from θ(0) and find one basin.
    assert e_gen == pytest.approx(ref.fun, rel=1e-4)
    if name == "over-constrained":  # a unique minimum; the singular set's minima form a manifold
        assert np.allclose(traj.theta[0, -1].numpy(), ref.x, atol=1e-3)


# -- statuses ----------------------------------------------------------------------------------


def test_a_joint_limit_trap_is_a_local_minimum_not_convergence(planar5):
    """G is reachable (it is where θ* puts the end-effector), but from θ(0) the flow turns joint 1
    the other way round and pins it at its limit π: A → ∞ with p held by the limit."""
    theta_star = torch.tensor([[-1.8, -0.3, -0.3, 0.0, 0.0]], dtype=torch.float64)
    goal = tuple(planar5.points(theta_star, [EE])[0, 0].tolist())
    traj = generate(planar5, [EE], [goal_planner(goal)])
    assert traj.status == (Status.LOCAL_MINIMUM,)
    assert float(traj.error[0, 0]) > 0.05  # far from converged
    assert float(traj.theta[0, -1, 0]) == pytest.approx(math.pi, abs=1e-3)
    assert math.isinf(float(traj.A[0, -1])) or float(traj.A[0, -1]) > 1e6


@pytest.mark.parametrize("lambda0", [10.0, 1e3])
def test_out_of_reach_goal_ends_stationary_stretched_toward_it(planar5, lambda0):
    goal = torch.tensor([3.0, 4.0], dtype=torch.float64)  # 5 m away; the arm reaches 2 m
    traj = generate(planar5, [EE], [goal_planner(tuple(goal.tolist()))], lambda0=lambda0)
    assert traj.status == (Status.STATIONARY,)
    for f in ("theta", "points", "V", "E", "lam", "delta", "targets", "weights"):
        assert torch.isfinite(getattr(traj, f)).all(), f
    # Least-squares reach, short of the full stretch by the posture term's pull ½|θ(0) - θ|²,
    # which the pull λ W δ outweighs as 1/λ: measured 5.5 mm at λ = 10, 1 µm at λ = 1e3.
    ee = traj.points[0, -1, 0]
    short = 1e-2 if lambda0 == 10.0 else 1e-5
    assert 2.0 - short < float(ee.norm()) <= 2.0
    assert float(torch.dot(ee, goal) / (ee.norm() * goal.norm())) > 1 - short  # pointing at G


@pytest.mark.parametrize(
    "solver",
    [{}, {"integrator": "ros34pw2"}, {"mode": "equilibrium"}, {"record": "final"}],
    ids=["path", "ros34pw2", "equilibrium", "final"],
)
def test_batched_equals_looped(planar5, solver):
    """Elements stop at different times (converged, trap, stationary): the working set is masked,
    then compacted, and every element's motion is the one it has alone."""
    solver = {**solver, "backend": "eager"}  # the eager loop's batching (a single run would
    # otherwise take a kernel the session's cache holds; the kernels' own: test_flow_compiled)
    goals = torch.tensor([[-0.2, 0.6], [1.0, 0.5], [0.3, -1.2], [3.0, 4.0]], dtype=torch.float64)
    theta0 = THETA0 + 0.1 * torch.arange(4, dtype=torch.float64)[:, None]
    batch = generate(planar5, [EE], [goal_planner(goals)], theta0, **solver)
    for b in range(4):
        one = generate(planar5, [EE], [goal_planner(tuple(goals[b].tolist()))], theta0[b], **solver)
        mine = batch.element(b)
        assert mine.status == one.status and int(mine.steps[0]) == int(one.steps[0])
        # The same operations per element; only batched reductions may round differently.
        assert torch.allclose(mine.theta, one.theta, rtol=0, atol=1e-12)
        assert torch.allclose(mine.V, one.V, rtol=1e-12, atol=0)


def test_final_record_keeps_the_first_and_last_rows_of_the_full_record(planar5):
    goals = torch.tensor([[-0.2, 0.6], [1.0, 0.5], [3.0, 4.0]], dtype=torch.float64)
    theta0 = THETA0.expand(3, -1)
    full = generate(planar5, [EE], [goal_planner(goals)], theta0)
    final = generate(planar5, [EE], [goal_planner(goals)], theta0, record="final")
    assert final.status == full.status and torch.equal(final.steps, full.steps)
    assert final.counts.tolist() == [2, 2, 2] and final.theta.shape[1] == 2
    for name in FIELDS:  # the same motion: only the rows in between are not kept
        assert torch.equal(final.padded(name)[:, 0], full.padded(name)[:, 0]), name
        assert torch.equal(final.final(name), full.final(name)), name


def test_storage_grows_with_the_steps_taken_not_with_the_longest_element(planar5):
    """10,000 goals: 9,999 at their start (converged at s = 0), one that runs to max_steps. The
    rows kept are each element's own (10,000 + 200 here), not 10,000 x 201 padded ones."""
    b, limit = 10_000, 200
    theta0 = THETA0.expand(b, -1)
    goals = planar5.points(theta0[:1], [EE])[0].expand(b, -1).clone()
    goals[0] = torch.tensor(GOAL, dtype=torch.float64)  # tol 1e-12: never met within 200 steps
    runs = {}
    for record in ("full", "final"):
        runs[record] = generate(
            planar5, [EE], [goal_planner(goals)], theta0, tol=1e-12, max_steps=limit, record=record
        )
    full, final = runs["full"], runs["final"]
    assert full.status[0] is Status.MAX_STEPS and int(full.steps[0]) == limit
    assert set(full.status[1:]) == {Status.CONVERGED} and int(full.steps[1:].max()) == 0
    row = sum(v[0].numel() * v.element_size() for v in full.data.values())  # bytes of one row
    assert int(full.counts.sum()) == b + limit and full.nbytes == (b + limit) * row
    assert final.nbytes == (b + 1) * row  # the first and the last row of the one that moved
    assert full.nbytes < 2e-2 * b * (limit + 1) * row  # the padded layout's size, for scale
    assert torch.equal(final.final("theta"), full.final("theta"))


def test_the_trajectory_is_made_of_ordinary_tensors_a_caller_can_differentiate(planar5):
    """The loop runs in inference mode; what it returns must not be inference tensors (those
    refuse autograd and in-place updates outside the mode), and a run inside a caller's own
    inference mode gives the same motion."""
    goals = torch.tensor([[-0.2, 0.6], [1.0, 0.5]], dtype=torch.float64)
    traj = generate(planar5, [EE], [goal_planner(goals)], THETA0.expand(2, -1))
    tensors = [*traj.data.values(), traj.counts, traj.steps]
    assert not any(t.is_inference() for t in tensors)
    theta = traj.final("theta").requires_grad_(True)
    planar5.points(theta, [EE]).sum().backward()  # autograd through the result works
    assert theta.grad is not None and torch.isfinite(theta.grad).all()
    traj.data["theta"].add_(0.0)  # and so do in-place updates
    with torch.inference_mode():
        again = generate(planar5, [EE], [goal_planner(goals)], THETA0.expand(2, -1))
    assert torch.equal(again.final("theta"), traj.final("theta"))


def test_float32_runs_in_float32_and_reaches_the_goal(planar5):
    net = ExactNetwork(planar5, [EE])
    planner = GoalPlanner(GOAL, weight=1.0, schedule="inverse-distance")
    gen = Generator.from_network(net, [planner], planar5.limits().float(), SolverConfig(tol=1e-3))
    traj = gen.run(THETA0.float())
    assert traj.status == (Status.CONVERGED,)
    assert all(traj.data[name].dtype == torch.float32 for name in FIELDS)
    # float32's ulp at 1 m is 1.2e-7: tol = 1 mm is met as in float64 (0.1 mm would be as well).
    assert float(traj.error[0, 0]) < 1e-3


def test_element_cat_and_the_ragged_arrays_give_back_each_elements_rows(planar5):
    goals = torch.tensor([[-0.2, 0.6], [1.0, 0.5], [3.0, 4.0]], dtype=torch.float64)
    traj = generate(planar5, [EE], [goal_planner(goals)], THETA0.expand(3, -1))
    parts = [traj.element(b) for b in range(3)]
    assert [int(p.counts[0]) for p in parts] == (traj.steps + 1).tolist()
    joined = Trajectory.cat(parts)
    ragged = traj.arrays("ragged")
    offsets = traj.offsets.tolist()
    for name in FIELDS:
        assert torch.equal(joined.padded(name), traj.padded(name)), name
        key = "lambda" if name == "lam" else name
        for b, p in enumerate(parts):  # element b's own rows, then its last row repeated
            rows = ragged[key][offsets[b] : offsets[b + 1]]
            assert torch.equal(rows, p.data[name]), name
            assert torch.equal(traj.padded(name)[b, : len(rows)], rows), name
            assert (traj.padded(name)[b, len(rows) :] == rows[-1]).all(), name


@pytest.mark.slow
def test_one_holder_per_subsystem_equals_one_holder_for_all(planar5):
    points = [VirtualPoint.joint(3), *NINE[5:], EE]
    planners = [BasePlanner(weight=0.3) for _ in points[:-1]] + [goal_planner()]
    for stop in ("goal", "rest"):
        trajs = []
        for split in (False, True):
            gen = Generator.from_network(
                ExactNetwork(planar5, points),
                planners,
                planar5.limits(),
                SolverConfig(stop=stop),
                split=split,
            )
            trajs.append(gen.run(THETA0))
        assert trajs[0].status == trajs[1].status and torch.equal(trajs[0].steps, trajs[1].steps)
        if stop == "goal":
            # Sums of per-holder partial sums in another order: rounding only. (The run on to the
            # rest, 841 steps into the singular end A → ∞, amplifies that rounding: there the
            # same statuses and step counts are what the holders must agree on.)
            assert torch.allclose(trajs[0].theta, trajs[1].theta, rtol=0, atol=1e-12)


# -- equilibrium mode --------------------------------------------------------------------------


@pytest.mark.slow
@pytest.mark.parametrize("name", ["fig8a", "fig8b", "fig8c", "fig8d", "fig9", "iiwa14_generate"])
def test_equilibrium_mode_reaches_the_same_targets_in_fewer_steps(name):
    """The postures that reach the targets form a set (every shipped config is redundant for its
    required points): both modes end in it, each where its steps enter it."""
    overrides = ["generation.solver.mode=equilibrium"]
    cfg = load_config(CONFIGS / f"{name}.yaml", GenerateConfig)
    path = build(cfg)[0].run(cfg.initial_posture())
    gen, theta0 = build(load_config(CONFIGS / f"{name}.yaml", GenerateConfig, overrides))
    eq = gen.run(theta0)
    assert eq.status == path.status == (Status.CONVERGED,)
    required = torch.tensor([pl.required for pl in gen.groups[0].planners])
    assert (eq.error[0, required] <= cfg.generation.solver.tol).all()
    assert int(eq.steps[0]) < int(path.steps[0])
    arm = cfg.arm.build()
    assert_v_monotone_and_limits(arm, cfg.virtual_points(), eq)


def test_equilibrium_mode_ends_at_the_unique_equilibrium_of_the_path_mode():
    """Fig. 8(a)'s config with its goal out of reach (5 m; the arm reaches 2 m): the equilibrium is
    the least-squares posture (unique: stretched toward G), at λ = 1e3 within 1 µm of full reach."""
    overrides = [
        "generation.planners=[{kind: goal, goal: [3.0, 4.0], weight: 1.0, "
        "schedule: inverse-distance}]",
        "generation.solver.lambda0=1000.0",
    ]
    runs = {}
    for mode in ("path", "equilibrium"):
        cfg = load_config(
            CONFIGS / "fig8a.yaml", GenerateConfig, [*overrides, f"generation.solver.mode={mode}"]
        )
        gen, theta0 = build(cfg)
        runs[mode] = gen.run(theta0)
    path, eq = runs["path"], runs["equilibrium"]
    assert eq.status == path.status == (Status.STATIONARY,)
    tol = cfg.generation.solver.tol
    # Within the goal tolerance: the end-effector [m], and the posture [rad] at the 0.4 m links'
    # scale (measured: 3e-8 m and 2e-7 rad; both stop at |δ| <= 1e-6 Σ E).
    assert float((eq.final("points") - path.final("points")).norm()) <= tol
    assert float((eq.final("theta") - path.final("theta")).norm()) <= tol / 0.4


@pytest.mark.parametrize("name", SETS)
def test_equilibrium_mode_ends_at_the_least_squares_point_of_the_path_mode(planar5, name):
    """Over-constrained and singular sets at λ = 1e6: a unique least-squares equilibrium."""
    n = len(SETS[name])
    rng = torch.Generator().manual_seed(5)
    weights = (0.1 + 0.9 * torch.rand(n, 1, generator=rng, dtype=torch.float64)).expand(n, 2)
    d_x = 0.1 * torch.randn(n, 2, generator=rng, dtype=torch.float64)  # 10 cm: not small
    x0 = planar5.points(THETA0[None], SETS[name])[0]
    runs = []
    for mode in ("path", "equilibrium"):
        planners = [
            GoalPlanner(
                tuple((x0[k] + d_x[k]).tolist()),
                weight=tuple(weights[k].tolist()),
                schedule="constant",  # the least-squares point (19) of a constant W
            )
            for k in range(n)
        ]
        runs.append(generate(planar5, SETS[name], planners, lambda0=1e6, tol=1e-10, mode=mode))
    path, eq = runs
    assert eq.status == path.status == (Status.STATIONARY,)
    # The default goal tolerance, 0.1 mm, on the points and (at 0.4 m links) on the posture;
    # measured 1e-9 m and 7e-7 rad.
    assert float((eq.final("points") - path.final("points")).norm(dim=-1).max()) <= 1e-4
    assert float((eq.final("theta") - path.final("theta")).norm()) <= 1e-4 / 0.4


def test_equilibrium_mode_takes_the_implicit_euler_step(planar5):
    with pytest.raises(ConfigError, match="solver.mode: equilibrium takes the Newton limit"):
        Generator.from_network(
            ExactNetwork(planar5, [EE]),
            [goal_planner()],
            planar5.limits(),
            SolverConfig(mode="equilibrium", integrator="heun"),
        )


# -- trained networks --------------------------------------------------------------------------


def test_trained_checkpoint_and_exact_network_reach_equilibria_within_the_training_error(tmp_path):
    from vanet.app.recipes.train_recipe import TrainConfig, train
    from vanet.training.checkpoint import FILE

    overrides = ["training.iterations=10", "training.checkpoint_every=1000"]
    result = train(
        load_config(CONFIGS / "train.yaml", TrainConfig, overrides), tmp_path, progress=False
    )
    weight_error = result.weight_error()
    assert 1e-4 < weight_error < 1e-2  # a network visibly off the true kinematics
    cfg = load_config(
        CONFIGS / "fig8a.yaml", GenerateConfig, [f"generation.network={tmp_path / FILE}"]
    )
    gen, theta0 = build(cfg)
    trained = gen.run(theta0)
    arm, _, exact = figure("fig8a")
    assert trained.status == exact.status == (Status.CONVERGED,)
    # The trained network's end-effector is at G; the true one is off by the network's error there,
    # at most Σ_j |w_j - l_j| <= 5 max |w - l| for the Fig. 5(b) network.
    true_ee = arm.points(trained.theta[0, -1][None], [EE])[0, 0]
    miss = float((true_ee - torch.tensor(GOAL, dtype=torch.float64)).norm())
    assert miss <= 5 * weight_error + 1e-4
    # Both equilibria are nearby (the flow is smooth in the network's weights).
    assert float((trained.theta[0, -1] - exact.theta[0, -1]).norm()) < 100 * weight_error


# -- the command -------------------------------------------------------------------------------


@pytest.mark.slow
def test_generate_command_writes_the_run_directory(tmp_path, capsys):
    out = tmp_path / "fig8a"
    assert main(["generate", str(CONFIGS / "fig8a.yaml"), "--out", str(out), "--quiet"]) == 0
    names = {p.name for p in out.iterdir()}
    assert {
        "trajectory.npz",
        "trajectory.json",
        "config.yaml",
        "stick_figure.png",
        "curves.png",
    } <= names
    data = np.load(out / "trajectory.npz")
    for key in ("s", "theta", "points", "V", "E", "lambda", "A", "status"):
        assert key in data.files
    assert data["status"].tolist() == ["converged"]
    assert "converged" in capsys.readouterr().out


@pytest.mark.slow
def test_random_goal_batch_prints_a_table_and_a_bad_config_leaves_nothing(tmp_path, capsys):
    out = tmp_path / "batch"
    args = ["generate", str(CONFIGS / "fig8a.yaml"), "--out", str(out), "--quiet"]
    assert main([*args, "--set", "generation.random_goals=40"]) == 0
    text = capsys.readouterr().out
    assert "40 elements" in text and "within 1 mm" in text
    assert np.load(out / "trajectory.npz")["theta"].shape[0] == 40
    bad = tmp_path / "bad"
    assert (
        main(
            [
                "generate",
                str(CONFIGS / "fig8c.yaml"),
                "--out",
                str(bad),
                "--set",
                "generation.fixed=[7]",
            ]
        )
        == 2
    )
    err = capsys.readouterr().err.strip()
    assert err.count("\n") == 0 and "generation.fixed[0]: joint 7 is not one of 1..5" in err
    assert not bad.exists()


def test_final_record_and_equilibrium_mode_from_the_command_line(tmp_path, capsys):
    out = tmp_path / "final"
    sets = [
        "generation.random_goals=40",
        "generation.solver.record=final",
        "generation.solver.mode=equilibrium",
    ]
    args = ["generate", str(CONFIGS / "fig8a.yaml"), "--out", str(out), "--quiet"]
    assert main([*args, *(a for kv in sets for a in ("--set", kv))]) == 0
    data = np.load(out / "trajectory.npz")
    assert data["theta"].shape == (40, 2, 5)  # each goal's start and end only
    assert "40 elements" in capsys.readouterr().out


class Remote(Exchange):
    """An exchange other than the in-process one (here adding in-process all the same)."""

    def layout(self, local):
        return local, 0

    def sum(self, partials):
        return InProcessExchange().sum(partials)

    def gather(self, parts):
        return InProcessExchange().gather(parts)


def test_a_compiled_kernel_needs_the_in_process_exchange(planar5):
    group = SubsystemGroup(ExactNetwork(planar5, [EE]), [goal_planner()])
    solver = SolverConfig(backend="compiled")
    gen = Generator([group], planar5.limits(), solver, exchange=Remote())
    with pytest.raises(
        ConfigError, match="no kernel covers this run .the subsystems are exchanged"
    ):
        gen.run(torch.full((1, 5), 0.3, dtype=torch.float64))
    auto = Generator([group], planar5.limits(), SolverConfig(), exchange=Remote())
    assert auto.run(torch.full((1, 5), 0.3, dtype=torch.float64)).backend == "eager"


def test_the_retired_compile_option_is_refused_with_a_hint(planar5):
    group = SubsystemGroup(ExactNetwork(planar5, [EE]), [goal_planner()])
    with pytest.raises(ConfigError, match="solver.compile: replaced by solver.backend"):
        Generator([group], planar5.limits(), SolverConfig(compile=True))
