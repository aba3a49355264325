"""Distributed PTP control (Sec. IV): the subsystems' torques, potentials, μ law, energy H, Figs. 12/14."""

from __future__ import annotations

import functools
import math

import numpy as np
import pytest
import torch
from conftest import CONFIGS

from vanet.app.cli import main
from vanet.app.config import load_config
from vanet.app.recipes.control_recipe import ControlConfig, build_controller, run_config
from vanet.app.reproduce.thresholds import H_RISE, MOVE, REACH
from vanet.arms import Link, PlanarArm
from vanet.arms.virtual import VirtualArmSet, VirtualPoint
from vanet.control import Controller, Multiplier, Status, Subsystems
from vanet.control.potentials import (
    POTENTIALS,
    Constant,
    JointDisplacement,
    Manipulability,
    Potential,
    manipulability,
    manipulability_bound,
)
from vanet.dynamics.planar_dynamics import PlanarDynamics
from vanet.errors import ConfigError
from vanet.networks import ExactNetwork, KinematicsNetwork

F64 = torch.float64
#: The figures' runs in the tests, over modest horizons where the behaviour is settled (the
#: configs run to rest or 30 s): Fig. 12(a) to rest (10.9 s), Fig. 12(b) 12 s (still to 5e-4 rad/s)
#: and 12(c) 3 s (joint 3 past −π), Fig. 14(a) to rest (9.5 s), Figs. 14(b)/(c) 3 s (postures set,
#: |δ| < 0.1 % of δ(0)).
SHORT = {
    "fig12a": ("fig12a",),
    "fig12b": ("fig12b",),
    "fig12c": ("fig12c", "control.t_final=3.0"),
    "fig14a": ("fig14a",),
    "fig14b": ("fig14b", "control.t_final=3.0"),
    "fig14c": ("fig14c", "control.t_final=3.0"),
}
FIGURES = tuple(SHORT.values())


@functools.cache
def run(name: str, *overrides: str):
    """One simulated run per (config, overrides), shared by the tests of this module."""
    return run_config(load_config(CONFIGS / f"{name}.yaml", ControlConfig, overrides))


def ee_error(r) -> float:
    return float((r.points[-1, -1] - r.targets[-1]).norm())


def random_theta(gen, b, m):
    return (torch.rand(b, m, generator=gen, dtype=F64) * 2 - 1) * math.pi


# ----------------------------------------------------------------------------------------------
# Each subsystem's virtual arm and torque


POINTS = (VirtualPoint(5), VirtualPoint(2, 0.5), VirtualPoint(1, 0.3), VirtualPoint.joint(3))


@pytest.mark.parametrize("orientation", [False, True])
def test_exact_kinematics_equal_the_arms_points_and_jacobians(orientation, gen):
    arm = PlanarArm([Link(0.3 + 0.1 * k) for k in range(5)], orientation=orientation)
    theta = random_theta(gen, 6, 5)
    x, j = ExactNetwork(arm, POINTS).points_and_jacobian(theta)
    torch.testing.assert_close(x, arm.points(theta, POINTS), atol=1e-15, rtol=0)
    torch.testing.assert_close(j, arm.jacobian(theta, POINTS), atol=1e-15, rtol=0)


def test_network_kinematics_take_each_input_gradient_by_autograd(planar5, gen):
    theta = random_theta(gen, 4, 5)
    net = ExactNetwork(planar5, POINTS)
    x, j = KinematicsNetwork.points_and_jacobian(net, theta)  # the generic path
    x_ref, j_ref = net.points_and_jacobian(theta)  # the exact network's closed form
    torch.testing.assert_close(x, x_ref, atol=1e-15, rtol=0)
    torch.testing.assert_close(j, j_ref, atol=1e-14, rtol=0)  # autograd vs closed form


FIVE = (VirtualPoint.joint(3), VirtualPoint.midpoint(4), VirtualPoint(5))


def five_link_controller(planar5, targets, points=FIVE):
    subs = Subsystems(
        ExactNetwork(planar5, points).points_and_jacobian,
        torch.tensor(targets, dtype=F64),
        torch.tensor([[50.0, 20.0], [100.0, 20.0], [150.0, 20.0]], dtype=F64),
        torch.tensor([[1.0, 0.5 * i, 0.2, 0.1, 0.05] for i in range(3)], dtype=F64),
        torch.full((3,), 1 / 3, dtype=F64),
    )
    theta0 = torch.tensor([0.2, 0.3, -0.4, 0.5, 0.6], dtype=F64)
    pot = JointDisplacement(planar5, theta0, 1.0)
    return Controller(PlanarDynamics(planar5, 9.81), subs, pot, Multiplier(50.0, 1e-3))


TARGETS = ([0.2, 0.5], [0.4, 0.4], [0.1, 0.9])


def test_subsystem_torques_are_eqs_32_33(planar5, gen):
    ctl = five_link_controller(planar5, TARGETS)
    theta, dtheta = random_theta(gen, 3, 5), torch.randn(3, 5, generator=gen, dtype=F64)
    q = torch.tensor([0.3, -1.0, 2.0], dtype=F64)
    s = ctl.evaluate(theta, dtheta, q)
    mu = 50.0 / (1 + torch.exp(-q))
    grad_q = theta - ctl.potential.theta0
    gravity = ctl.dynamics.gravity_torque(theta)
    subs = ctl.subsystems
    for i, p in enumerate(FIVE):
        x, jac = planar5.points(theta, [p])[:, 0], planar5.jacobian(theta, [p])[:, 0]
        delta = torch.einsum("blm,bl->bm", jac, subs.weights[i] * (subs.targets[i] - x))  # (33)
        tau = delta - mu[:, None] * grad_q - subs.damping[i] * dtheta + gravity / 3  # (32)
        torch.testing.assert_close(s.delta_i[:, i], delta, atol=1e-13, rtol=0)
        torch.testing.assert_close(s.tau_i[:, i], tau, atol=1e-12, rtol=0)
    torch.testing.assert_close(s.tau, s.tau_i.sum(1), atol=0, rtol=0)  # (31)


def test_a_subsystems_torque_depends_only_on_its_own_virtual_arm(planar5, gen):
    theta, dtheta = random_theta(gen, 2, 5), torch.randn(2, 5, generator=gen, dtype=F64)
    q = torch.zeros(2, dtype=F64)
    ref = five_link_controller(planar5, TARGETS).evaluate(theta, dtheta, q).tau_i
    moved = five_link_controller(planar5, (TARGETS[0], [-0.7, 0.1], TARGETS[2]))  # 2's goal
    other_arm = five_link_controller(planar5, TARGETS, (FIVE[0], VirtualPoint(2, 0.25), FIVE[2]))
    for ctl in (moved, other_arm):
        tau_i = ctl.evaluate(theta, dtheta, q).tau_i
        assert torch.equal(tau_i[:, 0], ref[:, 0]) and torch.equal(tau_i[:, 2], ref[:, 2])
        assert not torch.allclose(tau_i[:, 1], ref[:, 1])


# ----------------------------------------------------------------------------------------------
# Potentials and the multiplier


@pytest.mark.parametrize("name", sorted(POTENTIALS))
@pytest.mark.parametrize("m", [3, 5])
def test_potential_gradients_match_central_differences(name, m, gen):
    arm = PlanarArm([Link(0.3 + 0.2 * k) for k in range(m)])
    theta0 = random_theta(gen, 1, m)[0]
    pot = POTENTIALS[name](arm, theta0, 1.0)
    theta = random_theta(gen, 5, m)
    grad = pot.gradient(theta)
    if name != "constant":  # a constant has no graph to differentiate
        torch.testing.assert_close(grad, Potential.gradient(pot, theta), atol=1e-12, rtol=0)
    eps = 1e-6  # truncation O(eps²) ~ 1e-12, rounding ~ 1e-16 / eps ~ 1e-10
    for j in range(m):
        e = torch.zeros(m, dtype=F64)
        e[j] = eps
        fd = (pot.value(theta + e) - pot.value(theta - e)) / (2 * eps)
        torch.testing.assert_close(grad[:, j], fd, atol=1e-8, rtol=0)


def test_the_potentials_values(planar3, gen):
    theta0 = torch.tensor([0.1, 0.2, 0.3], dtype=F64)
    theta = random_theta(gen, 1000, 3)
    assert bool((Constant(planar3, theta0, 1.5).value(theta) == 1.5).all())
    d = JointDisplacement(planar3, theta0, 1.0).value(theta)
    torch.testing.assert_close(d, 0.5 * ((theta - theta0) ** 2).sum(-1) + 1.0, atol=1e-15, rtol=0)
    w = manipulability(planar3, theta)
    jac = planar3.jacobian(theta, [VirtualPoint(3)])[:, 0]
    torch.testing.assert_close(w, torch.linalg.svdvals(jac).prod(-1), atol=1e-12, rtol=0)  # σ1 σ2
    assert float(w.max()) <= manipulability_bound(planar3)  # the bound holds ...
    q3 = Manipulability(planar3, theta0, 1.0).value(theta)
    assert float(q3.min()) >= 1.0  # ... so the maximised potential stays >= ε3 > 0


@pytest.mark.parametrize("scaled", [True, False])
def test_the_multiplier_decreases_and_keeps_h_monotone(scaled):
    mult = Multiplier(gamma_max=50.0, alpha=0.1, scaled=scaled)
    q = torch.linspace(-5, 5, 11, dtype=F64)
    eps = 1e-6
    torch.testing.assert_close(
        mult.slope(q), (mult.mu(q + eps) - mult.mu(q - eps)) / (2 * eps), atol=1e-8, rtol=0
    )
    assert bool((mult.slope(q) > 0).all())  # γ' > 0: (42)'s "γ' < 0" is a misprint
    delta, pot = torch.full_like(q, 3.0), torch.full_like(q, 2.0)
    dq, dmu = mult.rates(q, delta, pot)
    assert bool((dq < 0).all()) and bool((dmu < 0).all())
    torch.testing.assert_close(dmu, mult.slope(q) * dq, atol=1e-12, rtol=1e-12)
    # (43): n Q μ̇ = −n a(q) |δ| with a = α γ'(q) (Sec. IV-D.2) or a = α (42)
    a = 0.1 * mult.slope(q) if scaled else torch.full_like(q, 0.1)
    torch.testing.assert_close(pot * dmu, -a * delta, atol=1e-12, rtol=1e-12)


# ----------------------------------------------------------------------------------------------
# The closed loop


def short(name: str, t_final: float) -> tuple[str, ...]:
    return (name, f"control.t_final={t_final}")


def test_gravity_compensation_makes_the_motion_independent_of_gravity():
    rk4 = ("control.integrator.name=rk4", "control.integrator.dt=0.002")
    on = run(*short("fig12a", 0.4), *rk4)
    off = run(*short("fig12a", 0.4), *rk4, "control.gravity=0.0")
    torch.testing.assert_close(on.theta, off.theta, atol=1e-12, rtol=0)  # G^i sums to G: exact


def test_network_and_exact_kinematics_give_the_same_motion():
    exact = run(*short("fig14a", 0.1))
    network = run(*short("fig14a", 0.1), "control.kinematics=exact-network")
    # the Jacobians differ by rounding (1e-15, above); through 0.1 s of adaptive steps that grew
    # to 2e-10 rad, far inside the integrator's rtol 1e-6
    torch.testing.assert_close(network.theta, exact.theta, atol=1e-8, rtol=0)


@pytest.mark.slow
@pytest.mark.parametrize("spec", FIGURES, ids=lambda spec: spec[0])
def test_h_never_increases_and_h_plus_dissipation_is_conserved(spec):
    r = run(*spec)
    h0 = float(r.H[0])
    # dopri5 at rtol 1e-6 over up to 6000 steps: the measured |H + D − H(0)| is at most 6e-5 J
    # = 2e-7 H(0) (Fig. 12(a)), so 1e-6 H(0) bounds it; one sample's share of that error is far
    # below 1e-7 H(0), which is in turn far below what H loses in any second of these runs
    assert float(r.H.diff().max()) <= 1e-7 * h0
    assert float((r.H + r.dissipated - h0).abs().max()) <= 1e-6 * h0
    assert float(r.H[-1]) < h0


def test_fig12a_joint_3_passes_minus_pi_and_the_end_effector_rests_at_the_goal():
    """Fig. 12(a) with the default config (the paper's plant, no stops): "the third joint rotated
    largely. As a result, the second and third links were overlapped" is the motion: joint 3 turns
    through −π (links 2 and 3 pass over each other) on the way, and the arm comes to rest at X*."""
    r = run(*SHORT["fig12a"])
    # at rest by the config's criterion (max|θ̇_j| < 1e-4 rad/s, |δ| < 1e-4 N m), measured rather
    # than read from the status word
    assert float(r.dtheta[-1].abs().max()) < 1e-4 and float(r.delta[-1].norm()) < 1e-4
    assert float(r.t[-1]) < 30.0  # before the time cap
    assert float(r.theta[:, 2].min()) < -math.pi  # joint 3 passes −π ...
    assert ee_error(r) <= REACH.value  # ... and the end-effector rests within the report's 1 mm
    h0 = float(r.H[0])
    assert float(r.H.diff().max()) <= H_RISE.value * h0  # (43), up to the integrator's rtol


def test_fig12b_with_the_rules_mu_spent_the_arm_rests_at_the_goal():
    """The μ rule of Sec. IV (docs/control.md: α₀ = 1, q̇ = −|δ|/Q): μ is spent within tens of
    milliseconds, long before joint 3 swings (t ≈ 0.2 s), so the arm comes to rest at X*, where no
    posture is an equilibrium with μ > 0; Q2 then cannot keep joint 3 off −π (the price the rule
    predicts, written before the run)."""
    r = run(*SHORT["fig12b"])
    spent = int((r.mu <= 0.01 * r.mu[0]).nonzero()[0])
    swing = int((r.theta[:, 2] <= -math.pi).nonzero()[0])
    assert float(r.t[spent]) < float(r.t[swing])  # μ at 1 % of μ(0) before joint 3 passes −π
    assert float(r.dtheta[-1].abs().max()) < 1e-4 and float(r.delta[-1].norm()) < 1e-4  # rest
    assert ee_error(r) <= REACH.value  # at X*, within the report's 1 mm


@pytest.mark.slow
def test_fig12c_with_the_rules_mu_spent_joint_3_passes_minus_pi_and_the_arm_reaches():
    r = run("fig12c")
    assert float(r.theta[:, 2].min()) < -math.pi
    assert ee_error(r) <= REACH.value


def test_no_posture_at_the_goal_is_an_equilibrium_with_mu_above_zero():
    """At X* (38) at rest needs μ ∂Q/∂θ = δ = 0: ∂Q2/∂θ = θ − θ(0) vanishes only at θ(0), and
    every critical point of the manipulability puts the end-effector elsewhere than |X*| = 1.5 m
    from the base (docs/control.md, "The μ rule of Sec. IV")."""
    cfg = load_config(CONFIGS / "fig12c.yaml", ControlConfig)
    arm, ee = cfg.arm.build(), cfg.virtual_points()
    ctl, _ = build_controller(cfg)
    x_star = torch.tensor([0.0, 1.5], dtype=F64)
    # postures at X*: joints 2, 3 on a grid, kept where the end-effector is 1.5 m from the base,
    # then joint 1 turns it onto X* (the manipulability does not depend on θ1)
    grid = torch.linspace(-3.1, 3.1, 311, dtype=F64)  # 0.02 rad apart
    t2, t3 = torch.meshgrid(grid, grid, indexing="ij")
    th = torch.stack((torch.zeros_like(t2), t2, t3), -1).reshape(-1, 3)
    x = arm.points(th, ee)[:, 0]
    th = th[(x.norm(dim=-1) - 1.5).abs() < 2e-3]
    x = arm.points(th, ee)[:, 0]
    th[:, 0] = math.pi / 2 - torch.atan2(x[:, 1], x[:, 0])
    assert float((arm.points(th, ee)[:, 0] - x_star).norm(dim=-1).max()) < 3e-3
    assert len(th) > 20  # the self-motion was sampled
    # Q3's pull at each: a critical point of w within the grid's 0.02 rad would leave a sample
    # within about 0.02 |∇²w| of 0, and |∇²w| is a few m²/rad² (w <= 1.84 m² over angles of 1 rad):
    # under 0.1 m²/rad. None comes near.
    assert float(ctl.potential.gradient(th).norm(dim=-1).min()) > 0.1


def test_fig14a_both_points_reach_the_goal_and_rest_with_delta_zero():
    r = run(*SHORT["fig14a"])
    assert r.status == Status.AT_GOAL
    errors = (r.points[-1] - r.targets).norm(dim=-1)
    assert float(errors.max()) < 1e-3
    assert float(r.delta[-1].norm()) < 1e-4  # the rest tolerance: δ = 0 (44)


@pytest.mark.parametrize("spec", FIGURES[3:], ids=lambda spec: spec[0])
def test_the_final_posture_solves_eq_45(spec):
    cfg = load_config(CONFIGS / f"{spec[0]}.yaml", ControlConfig)
    r = run(*spec)
    vset = VirtualArmSet(cfg.arm.build(), cfg.virtual_points())
    theta_f = r.theta[-1:]
    jv = vset.concatenated_jacobian(theta_f)[0]  # (l n, m)
    w = torch.cat([torch.tensor(s.weight, dtype=F64) for s in cfg.control.subsystems])
    lhs = jv.T @ (w * (r.targets - r.points[-1]).reshape(-1))  # J_vᵀ W (X* − X(t_f)) = δ (44)
    torch.testing.assert_close(lhs, r.delta[-1], atol=1e-9, rtol=0)
    assert float(lhs.norm()) < 0.05 * float(r.delta[0].norm())  # (45): near equilibrium


def test_fig14b_virtual_points_are_pulled_toward_the_goal():
    r = run(*SHORT["fig14b"])
    goal = r.targets[-1]
    start, end = r.points[0, :-1], r.points[-1, :-1]
    toward = ((end - start) * (goal - start)).sum(-1) / (goal - start).norm(dim=-1)
    # the points on links 3-5 are pulled toward G by more than the report's 1 mm (MOVE), the
    # more the nearer the end-effector; those on links 1-2 hold their positions to within 3 cm
    # (the arm's base barely turns)
    assert bool((toward[4:] > MOVE.value).all()) and bool((toward[4:].diff() > 0).all())
    assert float((end[:4] - start[:4]).norm(dim=-1).max()) < 0.03
    assert ee_error(r) < 0.15 * float((r.points[0, -1] - goal).norm())  # the end-effector nears G


def test_fig14c_virtual_points_end_nearer_the_base():
    b, c = run(*SHORT["fig14b"]), run(*SHORT["fig14c"])
    start, end_c, end_b = (x[:-1].norm(dim=-1) for x in (c.points[0], c.points[-1], b.points[-1]))
    # points on link 1 keep their distance to the base whatever θ; all others come closer
    assert bool((end_c[2:] < start[2:] - 0.05).all())
    assert bool((end_c[2:] < end_b[2:]).all())
    assert ee_error(c) < 0.05  # while the end-effector reaches the goal


def test_a_trained_checkpoint_drives_the_arm_like_the_exact_kinematics(tmp_path):
    from vanet.app.recipes.train_recipe import TrainConfig, train
    from vanet.training.checkpoint import FILE

    overrides = ["training.iterations=10", "training.checkpoint_every=1000"]
    result = train(
        load_config(CONFIGS / "train.yaml", TrainConfig, overrides), tmp_path, progress=False
    )
    weight_error = result.weight_error()  # a few mm: visibly off the true kinematics
    trained = run(*short("fig14a", 0.1), f"control.kinematics={tmp_path / FILE}")
    exact = run(*short("fig14a", 0.1))
    gap = float((trained.theta - exact.theta).abs().max())
    # J_v^i and X_v^i are off by O(weight error); over 0.1 s the postures differ by the same order
    assert 0 < gap < 10 * weight_error
    with pytest.raises(ConfigError, match="has no subsystem for link 1 @ 0.50"):
        build_controller(
            load_config(
                CONFIGS / "fig14b.yaml", ControlConfig, [f"control.kinematics={tmp_path / FILE}"]
            )
        )


# ----------------------------------------------------------------------------------------------
# Configs and the command


@pytest.mark.parametrize(
    ("override", "message"),
    [
        ("control.subsystems=[]", "control.subsystems: 0 given for 1 points"),
        ("control.potential.name=nope", "control.potential.name: unknown potential 'nope'"),
        ("control.subsystems.0.damping=[1.0]", "control.subsystems[0].damping: expected 3 values"),
        ("control.integrator.name=euler", "control.integrator.name: unknown integrator 'euler'"),
        ("control.t_final=-1", "control.t_final: must be > 0"),
    ],
)
def test_bad_configs_are_refused_in_one_line(override, message):
    with pytest.raises(ConfigError) as info:
        load_config(CONFIGS / "fig12a.yaml", ControlConfig, [override])
    assert message in str(info.value) and "\n" not in str(info.value)


def test_the_command_writes_the_run_and_a_failure_leaves_nothing(tmp_path, capsys):
    out = tmp_path / "run"
    args = ["control", str(CONFIGS / "fig12b.yaml"), "--out", str(out), "--quiet"]
    assert main([*args, "--set", "control.t_final=0.05"]) == 0
    files = {p.name for p in out.iterdir()}
    assert {
        "trajectory.npz",
        "trajectory.json",
        "config.yaml",
        "stick_figure.png",
        "curves.png",
    } <= files
    data = np.load(out / "trajectory.npz")
    for key in ("t", "theta", "dtheta", "tau", "tau_i", "points", "H", "mu", "q"):
        assert key in data.files
    assert data["tau_i"].shape[1:] == (1, 3)
    bad = tmp_path / "bad"
    diverging = ["--set", "control.integrator.name=rk4", "--set", "control.integrator.dt=0.5"]
    assert (
        main(
            [
                "control",
                "--config",
                str(CONFIGS / "fig12a.yaml"),
                "--out",
                str(bad),
                "--quiet",
                *diverging,
            ]
        )
        == 2
    )
    assert "diverged" in capsys.readouterr().err
    assert not bad.exists() and [p.name for p in tmp_path.iterdir()] == ["run"]


def test_build_controller_shares_gravity_and_holds_targets():
    cfg = load_config(CONFIGS / "fig14b.yaml", ControlConfig)
    ctl, theta0 = build_controller(cfg)
    assert ctl.n == 10 and float(ctl.subsystems.gravity_shares.sum()) == pytest.approx(1.0)
    start = ctl.dynamics.arm.points(theta0[None], cfg.virtual_points())[0]
    torch.testing.assert_close(ctl.subsystems.targets[:-1], start[:-1], atol=0, rtol=0)  # "hold"
