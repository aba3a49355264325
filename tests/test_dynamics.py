"""The plant (27): M, h, G against independent references, energy, a pendulum, stops, integrators."""

from __future__ import annotations

import math

import pytest
import torch
from conftest import TABLE1, TABLE2
from scipy.special import ellipj, ellipk

from vanet.arms import Link, PlanarArm
from vanet.arms.virtual import VirtualPoint
from vanet.dynamics.planar_dynamics import STANDARD_GRAVITY, JointStops, PlanarDynamics
from vanet.errors import ArmError, VanetError
from vanet.integrators import ODE_INTEGRATORS as INTEGRATORS
from vanet.integrators import RK4, Bosh3, Dopri5

F64 = torch.float64
ARMS = {
    "table1": TABLE1,
    "table2": TABLE2,
    "uneven": [Link(0.3, 2.0, 0.1, 0.02), Link(0.7, 0.5, 0.5, 0.01), Link(0.2, 1.5, 0.2, 0.0)],
}


def random_state(gen: torch.Generator, b: int, m: int) -> tuple[torch.Tensor, torch.Tensor]:
    theta = (torch.rand(b, m, generator=gen, dtype=F64) * 2 - 1) * math.pi
    dtheta = torch.randn(b, m, generator=gen, dtype=F64)
    return theta, dtheta


def christoffel_h(dyn: PlanarDynamics, theta: torch.Tensor, dtheta: torch.Tensor):
    """h_i = Σ_jk (∂M_ij/∂θ_k − ½ ∂M_jk/∂θ_i) θ̇_j θ̇_k and C_ij = Σ_k Γ_ijk θ̇_k, from autograd of M."""
    dm = torch.autograd.functional.jacobian(lambda t: dyn.mass_matrix(t[None])[0], theta)
    gamma = 0.5 * (dm + dm.permute(0, 2, 1) - dm.permute(2, 1, 0))  # Γ_ijk
    c = torch.einsum("ijk,k->ij", gamma, dtheta)
    return c @ dtheta, c, torch.einsum("ijk,k->ij", dm, dtheta)  # h, C, Ṁ


@pytest.mark.parametrize("name", ARMS)
def test_mass_matrix_is_spd_and_equals_sum_over_links(name, gen):
    arm = PlanarArm(ARMS[name])
    dyn = PlanarDynamics(arm)
    theta, _ = random_state(gen, 16, arm.n_joints)
    mass = dyn.mass_matrix(theta)
    assert torch.equal(mass, mass.mT) or torch.allclose(mass, mass.mT, atol=1e-15, rtol=0)
    assert bool((torch.linalg.eigvalsh(mass) > 0).all())
    # independent: Σ_k m_k J_ckᵀ J_ck + I_k a_k a_kᵀ, with the arm's own Jacobians of the centres
    coms = [VirtualPoint(k + 1, lk.com / lk.length) for k, lk in enumerate(arm.links)]
    jac = arm.jacobian(theta, coms)  # (B, m, 2, m)
    ref = torch.zeros_like(mass)
    for k, lk in enumerate(arm.links):
        a = (torch.arange(arm.n_joints) <= k).to(F64)
        ref += lk.mass * jac[:, k].mT @ jac[:, k] + lk.inertia * torch.outer(a, a)
    torch.testing.assert_close(mass, ref, atol=1e-13, rtol=0)  # float64 rounding of O(1) sums


@pytest.mark.parametrize("name", ARMS)
def test_coriolis_is_the_christoffel_term_of_m_and_mdot_minus_2c_is_skew(name, gen):
    arm = PlanarArm(ARMS[name])
    dyn = PlanarDynamics(arm)
    theta, dtheta = random_state(gen, 4, arm.n_joints)
    h = dyn.coriolis(theta, dtheta)
    for b in range(theta.shape[0]):
        h_ref, c, mdot = christoffel_h(dyn, theta[b], dtheta[b])
        torch.testing.assert_close(h[b], h_ref, atol=1e-12, rtol=0)  # float64, O(1) terms
        skew = mdot - 2 * c
        torch.testing.assert_close(skew, -skew.T, atol=1e-12, rtol=0)
        quad = dtheta[b] @ (mdot @ dtheta[b]) - 2 * dtheta[b] @ h[b]  # θ̇ᵀ(Ṁ − 2C)θ̇ with our h
        assert abs(float(quad)) < 1e-11  # same rounding as above, summed over m² terms


def test_gravity_is_the_gradient_of_the_potential_energy(planar3, gen):
    dyn = PlanarDynamics(planar3, gravity=STANDARD_GRAVITY)
    theta, _ = random_state(gen, 8, 3)
    t = theta.clone().requires_grad_(True)
    (grad,) = torch.autograd.grad(dyn.potential_energy(t).sum(), t)
    torch.testing.assert_close(dyn.gravity_torque(theta), grad, atol=1e-12, rtol=0)
    eps = 1e-6  # central differences: truncation O(eps²) ~ 1e-11, rounding ~ 1e-16 / eps
    for j in range(3):
        e = torch.zeros(3, dtype=F64)
        e[j] = eps
        fd = (dyn.potential_energy(theta + e) - dyn.potential_energy(theta - e)) / (2 * eps)
        torch.testing.assert_close(dyn.gravity_torque(theta)[:, j], fd, atol=1e-8, rtol=0)
    assert bool((PlanarDynamics(planar3).gravity_torque(theta) == 0).all())


def test_terms_equal_the_separate_methods(planar5, gen):
    dyn = PlanarDynamics(planar5, gravity=STANDARD_GRAVITY)
    theta, dtheta = random_state(gen, 5, 5)
    mass, h, g = dyn.terms(theta, dtheta)
    torch.testing.assert_close(mass, dyn.mass_matrix(theta), atol=0, rtol=0)
    torch.testing.assert_close(h, dyn.coriolis(theta, dtheta), atol=0, rtol=0)
    torch.testing.assert_close(g, dyn.gravity_torque(theta), atol=0, rtol=0)


def free_motion(dyn: PlanarDynamics):
    """ẏ for τ = 0 and no damping, y = (θ, θ̇)."""
    m = dyn.n_joints

    def f(t, y):
        return torch.cat(
            (y[:, m:], dyn.acceleration(y[:, :m], y[:, m:], torch.zeros_like(y[:, m:]))), -1
        )

    return f


def energy(dyn: PlanarDynamics, y: torch.Tensor) -> torch.Tensor:
    m = dyn.n_joints
    return dyn.kinetic_energy(y[:, :m], y[:, m:]) + dyn.potential_energy(y[:, :m])


def integrate(integrator, f, y, t_final):
    t = 0.0
    while t < t_final - 1e-12:
        step = integrator.step(f, t, y, min(integrator.dt, t_final - t))
        y, t = step.y, t + step.dt
        integrator.dt = step.dt_next
    return y


@pytest.mark.parametrize("integrator", [RK4(1e-3), Dopri5(1e-3, rtol=1e-9, atol=1e-11)])
def test_energy_is_conserved_without_torque_or_damping(planar3, integrator):
    dyn = PlanarDynamics(planar3, gravity=STANDARD_GRAVITY)
    y0 = torch.tensor([[0.3, -1.0, 2.0, 1.0, -2.0, 3.0]], dtype=F64)  # fast, joint 3 whipping
    e0 = float(energy(dyn, y0))
    y = integrate(integrator, free_motion(dyn), y0, 1.0)
    # RK4 at 1 ms: O(dt⁴) ~ 1e-9 relative over 1 s (measured 3e-9 J of 9 J in 2 s); dopri5 at
    # rtol 1e-9 keeps each step's error below ~1e-9 of the state, ~300 steps
    assert abs(float(energy(dyn, y)) - e0) < 1e-7 * abs(e0)


def test_one_link_pendulum_matches_the_exact_solution():
    link = Link(0.6, 1.5, 0.25, 0.02)
    dyn = PlanarDynamics(PlanarArm([link]), gravity=STANDARD_GRAVITY)
    amplitude = 2.0  # rad from the hanging position θ = −π/2: far from small-angle
    y0 = torch.tensor([[-math.pi / 2 + amplitude, 0.0]], dtype=F64)
    omega = math.sqrt(
        link.mass * STANDARD_GRAVITY * link.com / (link.inertia + link.mass * link.com**2)
    )
    k2 = math.sin(amplitude / 2) ** 2
    period = 4 * ellipk(k2) / omega
    integrator = Dopri5(1e-3, rtol=1e-11, atol=1e-13)
    t, y = 0.0, y0
    for t_next in torch.linspace(0.1, period, 20).tolist():
        y = integrate(integrator, free_motion(dyn), y, t_next - t)
        t = t_next
        sn = ellipj(ellipk(k2) - omega * t, k2)[0]  # φ(t) = 2 asin(k sn(K − ω t, k))
        exact = -math.pi / 2 + 2 * math.asin(math.sqrt(k2) * sn)
        assert abs(float(y[0, 0]) - exact) < 1e-8  # rtol 1e-11 per step, ~1e3 steps
    assert abs(float(y[0, 0]) - float(y0[0, 0])) < 1e-8  # back at the start after one period


def test_stops_push_back_never_pull_and_never_create_energy():
    limits = torch.tensor([[-1.0, 1.0], [-0.5, 2.0]], dtype=F64)
    stops = JointStops(limits, stiffness=1e3, damping=50.0)
    theta = torch.tensor([[1.1, 0.0], [-1.2, 2.3], [0.2, -0.7], [1.05, 2.1]], dtype=F64)
    dtheta = torch.tensor([[-50.0, 1.0], [3.0, 2.0], [1.0, 1.0], [1.0, -80.0]], dtype=F64)
    torque, stored, dissipation = stops.evaluate(theta, dtheta)
    pen = stops.penetration(theta)
    assert bool((torque * pen <= 0).all())  # pushes back into the range (or not at all)
    assert bool((torque[pen == 0] == 0).all())
    assert bool((dissipation >= 0).all())
    torch.testing.assert_close(stored, 0.5 * 1e3 * (pen * pen).sum(-1), atol=0, rtol=0)
    assert stops.evaluate(torch.zeros(1, 2, dtype=F64), torch.ones(1, 2, dtype=F64)) is None


def test_a_pendulum_bounces_off_an_elastic_stop_without_losing_energy():
    link = Link(0.5, 1.0, 0.25, 0.01, limits=(-math.pi, -1.2))
    arm = PlanarArm([link])
    dyn = PlanarDynamics(arm, gravity=STANDARD_GRAVITY, stops=JointStops(arm.limits(), 1e4, 0.0))
    y0 = torch.tensor([[-2.5, 0.0]], dtype=F64)  # falls from −2.5 rad, swings up into θ_max
    integrator, y, t, highest = Dopri5(1e-4, rtol=1e-9, atol=1e-11), y0, 0.0, -math.inf
    while t < 0.8:
        step = integrator.step(free_motion(dyn), t, y, integrator.dt)
        y, t, integrator.dt = step.y, t + step.dt, step.dt_next
        highest = max(highest, float(y[0, 0]))
    assert highest > -1.2  # it did swing into the stop (and back: energy is checked after)
    e0 = float(energy(dyn, y0))
    # elastic (c = 0): conserved; dopri5 at rtol 1e-9 kept it to 1e-8 relative (measured 6e-9),
    # 100x margin for the kink of the force at contact
    assert abs(float(energy(dyn, y)) - e0) < 1e-6 * abs(e0)
    stops = JointStops(arm.limits(), 1e4, 1e3)
    damped = PlanarDynamics(arm, gravity=STANDARD_GRAVITY, stops=stops)
    y = integrate(Dopri5(1e-4, rtol=1e-6, atol=1e-8), free_motion(damped), y0, 0.8)
    assert float(energy(damped, y)) < e0 - 1e-3  # a damped stop absorbs energy


@pytest.mark.parametrize(
    ("cls", "order"), [(RK4, 4), (Dopri5, 5), (Bosh3, 3)], ids=["rk4", "dopri5", "bosh3"]
)
def test_integrators_reach_their_order_on_a_linear_oscillator(cls, order):
    def f(t, y):
        return torch.cat((y[:, 1:], -y[:, :1] - 0.1 * y[:, 1:]), -1)

    y0 = torch.tensor([[1.0, 0.0]], dtype=F64)
    ref = integrate(Dopri5(1e-3, rtol=1e-13, atol=1e-15), f, y0, 5.0)
    errors = []
    for dt in (0.1, 0.05):
        integ = RK4(dt) if cls is RK4 else cls(dt, rtol=1.0, atol=1.0)  # loose: never rejects
        y, t = y0, 0.0
        for _ in range(round(5.0 / dt)):
            y, t = integ.step(f, t, y, dt).y, t + dt
        errors.append(float((y - ref).abs().max()))
    observed = math.log2(errors[0] / errors[1])
    assert abs(observed - order) < 0.35  # the asymptotic slope, at steps 0.1 and 0.05 of ω = 1


def test_registry_and_argument_errors(planar3):
    assert set(INTEGRATORS) >= {"rk4", "dopri5", "bosh3"}
    with pytest.raises(ArmError, match="gravity"):
        PlanarDynamics(planar3, gravity=-1.0)
    with pytest.raises(VanetError, match="dt"):
        RK4(0.0)
    with pytest.raises(ArmError, match="stiffness"):
        JointStops(planar3.limits(), stiffness=0.0, damping=1.0)
