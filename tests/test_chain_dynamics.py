"""The general plant (27) of any URDF chain: against pinocchio, the planar closed form and physics."""

from __future__ import annotations

import math
import xml.etree.ElementTree as ET

import numpy as np
import pinocchio as pin
import pytest
import torch
from chain_cases import CHAINS, VERTICAL, random_state, random_urdf
from conftest import TABLE1, TABLE2

from vanet.arms import PlanarArm
from vanet.arms.chain_model import parse_chain_model, read_chain_model
from vanet.dynamics.chain_dynamics import ChainDynamics
from vanet.dynamics.planar_dynamics import STANDARD_GRAVITY, JointStops, PlanarDynamics
from vanet.errors import ArmError
from vanet.integrators import Dopri5

F64 = torch.float64


@pytest.fixture(scope="module")
def random_file(tmp_path_factory) -> str:
    path = tmp_path_factory.mktemp("urdf") / "random.urdf"
    path.write_text(random_urdf())
    return str(path)


def chain(name: str, random_file: str) -> tuple[ChainDynamics, pin.Model]:
    path, gravity = CHAINS[name]
    path = path or random_file
    model = pin.buildModelFromUrdf(path)
    model.gravity.linear = np.array(gravity)  # pinocchio defaults to (0, 0, -9.81)
    return ChainDynamics.from_urdf(path, gravity=gravity), model


@pytest.mark.parametrize("name", CHAINS)
def test_m_h_g_and_forward_dynamics_equal_pinocchio(name, random_file, gen):
    dyn, model = chain(name, random_file)
    data = model.createData()
    assert tuple(model.names)[1:] == dyn.model.joints  # the same joint order, base outwards
    theta, dtheta = random_state(gen, 16, dyn.n_joints)
    tau = torch.randn(theta.shape, generator=gen, dtype=F64) * 5
    mass, h, g = dyn.terms(theta, dtheta)
    ddtheta = dyn.acceleration(theta, dtheta, tau)
    kinetic, potential = dyn.kinetic_energy(theta, dtheta), dyn.potential_energy(theta)
    for b in range(theta.shape[0]):
        q, v, t = theta[b].numpy(), dtheta[b].numpy(), tau[b].numpy()
        m_ref = np.triu(pin.crba(model, data, q))  # pinocchio fills the upper triangle
        m_ref = m_ref + np.triu(m_ref, 1).T
        g_ref = pin.computeGeneralizedGravity(model, data, q)
        h_ref = pin.rnea(model, data, q, v, np.zeros_like(v)) - g_ref  # h + G at θ̈ = 0, less G
        # 1e-10 (the bound): float64 rounding of sums of O(10) terms is ~1e-14
        np.testing.assert_allclose(mass[b].numpy(), m_ref, atol=1e-10, rtol=0)
        np.testing.assert_allclose(h[b].numpy(), h_ref, atol=1e-10, rtol=0)
        np.testing.assert_allclose(g[b].numpy(), g_ref, atol=1e-10, rtol=0)
        np.testing.assert_allclose(  # θ̈ up to ~1e4 rad/s², cond(M) up to ~6e3: ~cond·eps relative
            ddtheta[b].numpy(), pin.aba(model, data, q, v, t), atol=1e-10, rtol=1e-12
        )
        assert float(kinetic[b]) == pytest.approx(
            pin.computeKineticEnergy(model, data, q, v), abs=1e-10
        )
        assert float(potential[b]) == pytest.approx(
            pin.computePotentialEnergy(model, data, q), abs=1e-10
        )


@pytest.mark.parametrize("links", [TABLE1, TABLE2], ids=["table1", "table2"])
@pytest.mark.parametrize("gravity", [0.0, STANDARD_GRAVITY])
def test_planar_closed_form_equals_the_general_algorithm(links, gravity, gen):
    arm = PlanarArm(links)
    stops = JointStops(torch.tensor([[-1.0, 1.0]] * arm.n_joints, dtype=F64), 2000.0, 200.0)
    fast = PlanarDynamics(arm, gravity, stops)
    general = ChainDynamics.planar(arm, gravity, stops)
    theta, dtheta = random_state(gen, 32, arm.n_joints)  # many beyond the ±1 rad stops
    tau = torch.randn(theta.shape, generator=gen, dtype=F64)
    for ours, ref in zip(general.terms(theta, dtheta), fast.terms(theta, dtheta)):
        torch.testing.assert_close(ours, ref, atol=1e-12, rtol=0)  # float64 rounding, O(10) terms
    torch.testing.assert_close(
        general.potential_energy(theta), fast.potential_energy(theta), atol=1e-12, rtol=0
    )
    torch.testing.assert_close(
        general.kinetic_energy(theta, dtheta),
        fast.kinetic_energy(theta, dtheta),
        atol=1e-12,
        rtol=0,
    )
    # the same system solved twice: rounding of ~1e-16 times M's condition number (~1e3),
    # relative to θ̈, which the stiff stops make ~1e4 rad/s² deep beyond the limits
    torch.testing.assert_close(
        general.acceleration(theta, dtheta, tau),
        fast.acceleration(theta, dtheta, tau),
        atol=1e-10,
        rtol=1e-12,
    )


def test_the_bundled_planar_urdf_is_the_table_i_arm(gen):
    urdf = ChainDynamics.from_urdf("planar3_table1.urdf", gravity=VERTICAL)
    fast = PlanarDynamics(PlanarArm(TABLE1), STANDARD_GRAVITY)
    theta, dtheta = random_state(gen, 8, 3)
    for ours, ref in zip(urdf.terms(theta, dtheta), fast.terms(theta, dtheta)):
        torch.testing.assert_close(ours, ref, atol=1e-12, rtol=0)  # float64 rounding


def christoffel(dyn: ChainDynamics, theta: torch.Tensor, dtheta: torch.Tensor) -> torch.Tensor:
    """h_i = Σ_jk (∂M_ij/∂θ_k − ½ ∂M_jk/∂θ_i) θ̇_j θ̇_k, from autograd of M."""
    dm = torch.autograd.functional.jacobian(lambda t: dyn.mass_matrix(t[None])[0], theta)
    return torch.einsum("ijk,j,k->i", dm - 0.5 * dm.permute(2, 1, 0), dtheta, dtheta)


@pytest.mark.parametrize("name", ["iiwa14", "random"])
def test_m_is_spd_h_is_the_christoffel_term_and_g_the_gradient_of_u(name, random_file, gen):
    dyn, _ = chain(name, random_file)
    theta, dtheta = random_state(gen, 4, dyn.n_joints)
    mass, h, _ = dyn.terms(theta, dtheta)
    assert torch.equal(mass, mass.mT)  # symmetric by construction
    assert bool((torch.linalg.eigvalsh(mass) > 0).all())
    for b in range(theta.shape[0]):
        torch.testing.assert_close(h[b], christoffel(dyn, theta[b], dtheta[b]), atol=1e-11, rtol=0)
    th = theta.clone().requires_grad_(True)
    (grad,) = torch.autograd.grad(dyn.potential_energy(th).sum(), th)
    torch.testing.assert_close(dyn.gravity_torque(theta), grad, atol=1e-12, rtol=0)  # rounding


@pytest.mark.parametrize("name", ["table1", "iiwa14", "random"])
def test_batched_equals_looped_and_float32_follows_float64(name, random_file, gen):
    dyn, _ = chain(name, random_file)
    theta, dtheta = random_state(gen, 8, dyn.n_joints)
    batched = dyn.terms(theta, dtheta)
    for b in range(theta.shape[0]):
        for whole, one in zip(batched, dyn.terms(theta[b : b + 1], dtheta[b : b + 1])):
            torch.testing.assert_close(whole[b : b + 1], one, atol=1e-13, rtol=0)  # kernel order
    single = dyn.terms(theta.float(), dtheta.float())
    for lo, hi in zip(single, batched):
        assert lo.dtype == torch.float32
        scale = float(hi.abs().max())
        torch.testing.assert_close(lo.double(), hi, atol=1e-5 * scale, rtol=0)  # ~100 ulp of f32


def energy_drift(dyn: ChainDynamics, theta: torch.Tensor, t_final: float, rtol: float):
    """Largest |E(t) − E(0)| of the unforced, undamped arm from rest, the largest K [J], steps."""
    m = dyn.n_joints

    def rhs(_t: float, y: torch.Tensor) -> torch.Tensor:
        th, dth = y[:, :m], y[:, m:]
        return torch.cat((dth, dyn.acceleration(th, dth, torch.zeros_like(th))), -1)

    def energy(y: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        kinetic = dyn.kinetic_energy(y[:, :m], y[:, m:])
        return kinetic + dyn.potential_energy(y[:, :m]), kinetic

    y = torch.cat((theta, torch.zeros_like(theta)), -1)
    integrator = Dopri5(0.01, rtol=rtol, atol=rtol)
    e0, t, dt, drift, kinetic, steps = energy(y)[0], 0.0, integrator.dt, 0.0, 0.0, 0
    with torch.inference_mode():
        while t < t_final:
            step = integrator.step(rhs, t, y, min(dt, t_final - t))
            y, t, dt, steps = step.y, t + step.dt, step.dt_next, steps + 1
            e, k = energy(y)
            drift, kinetic = max(drift, float((e - e0).abs().max())), max(kinetic, float(k.max()))
    return drift, kinetic, steps


@pytest.mark.slow
def test_energy_is_conserved_over_10_s_without_torques_or_damping(random_file):
    """The Table I arm swinging in the vertical plane about its hanging posture."""
    dyn, _ = chain("table1", random_file)
    theta, rtol = torch.tensor([[-math.pi / 2 + 0.5, 0.4, -0.4]], dtype=F64), 1e-8
    drift, kinetic, steps = energy_drift(dyn, theta, 10.0, rtol)
    assert kinetic > 1.0  # the arm swings: energy moves between K and U
    # The exact flow conserves E, so E drifts only by the energy of each step's local error.
    # Dopri5 keeps that error below rtol relative to the state (atol = rtol at |y| ~ 1), and E is
    # ~quadratic in the state, so a step changes E by at most ~2 rtol E_moving (E_moving ~ K_max):
    # over `steps` steps (~800), |ΔE| <= 2 steps rtol K_max.
    assert drift < 2 * steps * rtol * kinetic


@pytest.mark.parametrize("name", ["iiwa14", "random"])
def test_unforced_motion_keeps_energy_constant_at_every_state(name, random_file, gen):
    """dE/dt = ∇E · (θ̇, θ̈(τ = 0)) = 0 exactly: the flow of (27) conserves E = K + U."""
    dyn, _ = chain(name, random_file)
    theta, dtheta = random_state(gen, 8, dyn.n_joints)
    th, dth = theta.clone().requires_grad_(True), dtheta.clone().requires_grad_(True)
    energy = dyn.kinetic_energy(th, dth) + dyn.potential_energy(th)
    grad_theta, grad_dtheta = torch.autograd.grad(energy.sum(), (th, dth))
    ddtheta = dyn.acceleration(theta, dtheta, torch.zeros_like(theta))
    rate = (grad_theta * dtheta + grad_dtheta * ddtheta).sum(-1)  # dE/dt [W]
    power = (grad_theta * dtheta).abs().sum(-1)  # the size of the terms that must cancel
    assert bool((rate.abs() < 1e-12 * power.clamp_min(1.0)).all())  # float64 rounding


def test_the_reader_fuses_fixed_links_and_keeps_the_chain_order(random_file):
    model = read_chain_model(random_file)
    assert model.joints == ("j1", "j2", "j3", "j4", "j5", "j6")
    assert model.kinds == ("revolute", "revolute", "prismatic", "revolute", "revolute", "revolute")
    torch.testing.assert_close(
        model.axes.norm(dim=-1), torch.ones(6, dtype=F64), atol=1e-15, rtol=0
    )
    mass = {
        link.get("name"): float(link.find("inertial/mass").get("value"))
        for link in ET.fromstring(random_urdf()).iter("link")
    }
    fused = [mass["l1"], mass["l2"] + mass["fused"], mass["l3"], mass["l4"] + mass["side"]]
    expected = torch.tensor([*fused, mass["l5"], mass["l6"]], dtype=F64)  # the base counts nowhere
    torch.testing.assert_close(model.mass, expected, atol=1e-15, rtol=0)
    assert model.tip == "l6"


def urdf_with(joints: str, links: str = "a b") -> str:
    names = "".join(
        f'<link name="{n}"><inertial><mass value="1"/><inertia ixx="1" iyy="1" izz="1" ixy="0" ixz="0" iyz="0"/></inertial></link>'
        for n in links.split()
    )
    return f'<robot name="r">{names}{joints}</robot>'


@pytest.mark.parametrize(
    "text, message",
    [
        ("<robot", "not valid XML"),
        (
            urdf_with(
                '<joint name="j" type="floating"><parent link="a"/><child link="b"/></joint>'
            ),
            "joint type 'floating'",
        ),
        (
            urdf_with(
                '<joint name="j" type="revolute"><parent link="a"/><child link="x"/></joint>'
            ),
            "must both be defined",
        ),
        (urdf_with("", "a b"), "exactly one root link"),
        (urdf_with("", "a"), "no revolute or prismatic joint"),
        (
            urdf_with(
                '<joint name="j1" type="revolute"><parent link="a"/><child link="b"/></joint>'
                '<joint name="j2" type="revolute"><parent link="a"/><child link="c"/></joint>',
                "a b c",
            ),
            "not a serial chain",
        ),
        (
            urdf_with(
                '<joint name="j" type="revolute"><parent link="a"/><child link="b"/><axis xyz="0 0 0"/></joint>'
            ),
            "axis must be",
        ),
        (
            urdf_with(
                '<joint name="j" type="revolute"><parent link="a"/><child link="b"/><origin xyz="1 nan 0"/></joint>'
            ),
            "not finite",
        ),
        (
            urdf_with(
                '<joint name="j" type="revolute"><parent link="a"/><child link="b"/></joint>'
            ).replace('<mass value="1"/>', '<mass value="-1"/>', 1),
            "mass must be >= 0",
        ),
        (
            urdf_with(
                '<joint name="j" type="revolute"><parent link="a"/><child link="b"/></joint>'
            ).replace('ixy="0"', 'ixy="5"', 1),
            "not positive semi-definite",
        ),
    ],
)
def test_bad_urdfs_get_one_line_naming_the_file_and_the_fault(text, message):
    with pytest.raises(ArmError, match=message) as info:
        parse_chain_model(text, "robot.urdf")
    assert str(info.value).startswith("robot.urdf") and "\n" not in str(info.value)


def test_bad_arguments_are_refused(random_file):
    with pytest.raises(ArmError, match="gravity must be three finite numbers"):
        ChainDynamics.from_urdf("iiwa14.urdf", gravity=(0.0, float("nan"), 0.0))
    with pytest.raises(ArmError, match="gravity must be >= 0"):
        ChainDynamics.planar(PlanarArm(TABLE1), -1.0)
    with pytest.raises(ArmError, match="not found"):
        ChainDynamics.from_urdf("no_such_arm.urdf")
    dyn = ChainDynamics.from_urdf("iiwa14.urdf")
    with pytest.raises(ArmError, match=r"theta must have shape \(B, 7\)"):
        dyn.mass_matrix(torch.zeros(2, 6, dtype=F64))
