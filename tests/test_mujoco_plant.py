"""MuJoCo as an alternative plant: the same URDF, the same M and h + G, the same trajectories."""

from __future__ import annotations

import math

import pytest
import torch
from chain_cases import CHAINS, random_state
from conftest import TABLE1

from vanet.arms import PlanarArm
from vanet.dynamics.chain_dynamics import ChainDynamics
from vanet.dynamics.planar_dynamics import STANDARD_GRAVITY, PlanarDynamics
from vanet.integrators import RK4, Dopri5

pytest.importorskip("mujoco")  # the optional extra vanet[mujoco]

from vanet.dynamics.mujoco_plant import MujocoPlant  # noqa: E402

F64 = torch.float64


@pytest.fixture(scope="module")
def random_file(tmp_path_factory) -> str:
    from chain_cases import random_urdf

    path = tmp_path_factory.mktemp("urdf") / "random.urdf"
    path.write_text(random_urdf())
    return str(path)


@pytest.mark.parametrize("name", CHAINS)
def test_mujoco_compiles_the_same_m_and_bias(name, random_file, gen):
    path, gravity = CHAINS[name]
    plant = MujocoPlant.from_urdf(path or random_file, gravity)
    dyn = ChainDynamics.from_urdf(path or random_file, gravity=gravity)
    theta, dtheta = random_state(gen, 8, dyn.n_joints)
    mass, h, g = dyn.terms(theta, dtheta)
    for b in range(theta.shape[0]):
        m_ref, bias = plant.terms(theta[b], dtheta[b])
        # 1e-10 as against pinocchio: float64 rounding of O(10) sums is ~1e-14
        torch.testing.assert_close(mass[b], m_ref, atol=1e-10, rtol=0)
        torch.testing.assert_close(h[b] + g[b], bias, atol=1e-10, rtol=0)


def pd_torque(dyn: PlanarDynamics, goal: torch.Tensor):
    """A Fig. 12(a)-type drive: PD to a goal posture with gravity compensation [N m]."""

    def torque(_t: float, theta: torch.Tensor, dtheta: torch.Tensor) -> torch.Tensor:
        comp = dyn.gravity_torque(theta[None])[0]
        return 40.0 * (goal - theta) - 8.0 * dtheta + comp

    return torque


def test_a_pd_driven_second_matches_vanets_plant_step_for_step():
    """MuJoCo's RK4 with τ held per 2 ms step against the same scheme on vanet's Table I plant."""
    arm = PlanarArm(TABLE1)
    dyn, dt = PlanarDynamics(arm, STANDARD_GRAVITY), 2e-3
    plant = MujocoPlant.planar(arm, STANDARD_GRAVITY, dt)
    theta0 = torch.tensor([-0.5, 1.2, 0.8], dtype=F64)
    torque = pd_torque(dyn, torch.tensor([0.9, -0.4, 1.0], dtype=F64))
    run = plant.simulate(theta0, torch.zeros(3, dtype=F64), torque, 1.0)
    y, ours, integrator = torch.cat((theta0, torch.zeros(3, dtype=F64)))[None], [], RK4(dt)
    for k in range(len(run.t) - 1):
        tau = torque(k * dt, y[0, :3], y[0, 3:])[None]
        y = integrator.step(
            lambda _t, s, tau=tau: torch.cat(
                (s[:, 3:], dyn.acceleration(s[:, :3], s[:, 3:], tau)), -1
            ),
            k * dt,
            y,
            dt,
        ).y
        ours.append(y[0, :3])
    assert float((run.theta[-1] - run.theta[0]).abs().max()) > 0.5  # it moves
    # the same discrete scheme on the same equations: only rounding (~1e-16 rad a step) differs,
    # and the damped loop does not amplify it: 500 steps stay below ~1e-13 rad
    torch.testing.assert_close(torch.stack(ours), run.theta[1:], atol=1e-12, rtol=0)


def test_an_unforced_second_matches_vanets_continuous_solution():
    """Without torques, MuJoCo's RK4 at 1e-4 s against vanet's plant by Dopri5 at rtol 1e-11."""
    arm = PlanarArm(TABLE1)
    dyn = PlanarDynamics(arm, STANDARD_GRAVITY)
    plant = MujocoPlant.planar(arm, STANDARD_GRAVITY, 1e-4)
    theta0 = torch.tensor([-math.pi / 2 + 0.5, 0.4, -0.4], dtype=F64)
    run = plant.simulate(
        theta0, torch.zeros(3, dtype=F64), lambda *_: torch.zeros(3, dtype=F64), 1.0
    )
    y, t, integrator = (
        torch.cat((theta0, torch.zeros(3, dtype=F64)))[None],
        0.0,
        Dopri5(1e-3, 1e-11, 1e-11),
    )
    dt = integrator.dt
    zero = torch.zeros(1, 3, dtype=F64)
    while t < 1.0:
        step = integrator.step(
            lambda _t, s: torch.cat((s[:, 3:], dyn.acceleration(s[:, :3], s[:, 3:], zero)), -1),
            t,
            y,
            min(dt, 1.0 - t),
        )
        y, t, dt = step.y, t + step.dt, step.dt_next
    # RK4's global error is O(dt⁴): (1e-4 s)⁴ times the arm's rates (~10 rad/s, so ~1e4 per s⁴)
    # over 1 s is ~1e-12 rad; Dopri5's is ~rtol; 1e-8 leaves a margin for the swing's sensitivity
    torch.testing.assert_close(run.theta[-1], y[0, :3], atol=1e-8, rtol=0)
