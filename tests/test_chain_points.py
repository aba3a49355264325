"""Points read off the plant's joint frames (vanet.dynamics.chain_points) and the closed loop that shares them."""

from __future__ import annotations

import dataclasses

import pytest
import torch
from conftest import CONFIGS

from vanet.app.config import load_config
from vanet.app.recipes.control_recipe import ControlConfig, build_batch
from vanet.arms import PlanarArm
from vanet.arms.virtual import VirtualPoint
from vanet.control import Controller, ControlOptions, simulate_batch
from vanet.dynamics.chain_dynamics import ChainDynamics
from vanet.dynamics.chain_points import ChainPoints
from vanet.errors import ArmError
from vanet.integrators import ODE_INTEGRATORS
from vanet.networks import ExactNetwork

F64 = torch.float64
POINTS = [VirtualPoint.joint(4), VirtualPoint(2, 0.3), VirtualPoint.midpoint(6), VirtualPoint(7)]


@pytest.fixture(scope="module")
def iiwa() -> ChainDynamics:
    return ChainDynamics.from_urdf("iiwa14.urdf")


def _angles(b: int, seed: int = 0) -> torch.Tensor:
    gen = torch.Generator().manual_seed(seed)
    return 2 * torch.rand(b, 7, generator=gen, dtype=F64) - 1


def test_the_points_are_the_arms_and_the_networks(iiwa):
    theta = _angles(16)
    x, jac = ChainPoints(iiwa, POINTS)(theta)
    # the arm's points from its pytorch-kinematics structure (the same scan, other constants) and
    # the exact network's own 3 x 3 scan: the same products of rotations, so they differ by
    # rounding only (a few ulps of the ~1 m reach)
    pos, _, geo = iiwa.arm.frames_and_jacobian(theta, POINTS)
    net_x, net_jac = ExactNetwork(iiwa.arm, POINTS).points_and_jacobian(theta)
    for ref_x, ref_jac in ((pos, geo[:, :, :3]), (net_x, net_jac)):
        torch.testing.assert_close(x, ref_x, rtol=0, atol=1e-12)
        torch.testing.assert_close(jac, ref_jac, rtol=0, atol=1e-12)


def test_the_jacobian_is_the_derivative_of_the_points(iiwa):
    kin = ChainPoints(iiwa, POINTS)
    theta = _angles(3, seed=1)
    _, jac = kin(theta)
    for b in range(3):
        auto = torch.autograd.functional.jacobian(lambda t: kin(t[None])[0][0], theta[b])
        # autograd through the same frames: equal to rounding
        torch.testing.assert_close(jac[b], auto, rtol=0, atol=1e-12)
        step = 1e-6  # central differences: truncation ~ step² |∂³X| ~ 1e-12, rounding ~ 1e-10
        diff = torch.stack(
            [
                (kin((theta[b] + step * e)[None])[0] - kin((theta[b] - step * e)[None])[0])[0]
                / (2 * step)
                for e in torch.eye(7, dtype=F64)
            ],
            -1,
        )
        torch.testing.assert_close(jac[b], diff, rtol=0, atol=1e-8)


def test_batched_equals_looped_and_dtype_is_kept(iiwa):
    kin = ChainPoints(iiwa, POINTS)
    theta = _angles(5, seed=2)
    x, jac = kin(theta)
    for b in range(5):
        one_x, one_jac = kin(theta[b : b + 1])
        torch.testing.assert_close(x[b : b + 1], one_x, rtol=0, atol=1e-15)
        torch.testing.assert_close(jac[b : b + 1], one_jac, rtol=0, atol=1e-15)
    single = kin(theta.float())
    assert single[0].dtype == single[1].dtype == torch.float32
    # float32 rounding of ~1 m products of seven rotations
    torch.testing.assert_close(single[1].double(), jac, rtol=0, atol=1e-5)


def test_chain_points_refuse_what_they_do_not_model(iiwa):
    with pytest.raises(ArmError, match="outside the 7-link chain"):
        ChainPoints(iiwa, [VirtualPoint(8)])
    planar = ChainDynamics.planar(PlanarArm.uniform(3, 0.5))
    with pytest.raises(ArmError, match="spatial ChainArm"):
        ChainPoints(planar, [VirtualPoint(3)])


def _controllers(name: str, horizon: str = "0.1") -> tuple[Controller, Controller, torch.Tensor]:
    """The config's controller (shared frames) and the same loop on the exact network's points."""
    cfg = load_config(CONFIGS / f"{name}.yaml", ControlConfig, (f"control.t_final={horizon}",))
    shared, theta0, _ = build_batch(cfg)
    dyn = shared.dynamics
    net = ExactNetwork(dyn.arm, cfg.virtual_points())
    subs = dataclasses.replace(shared.subsystems, kinematics=net.points_and_jacobian)
    own = Controller(dyn, subs, shared.potential, shared.multiplier)
    return shared, own, theta0


def _states(theta0: torch.Tensor, b: int) -> torch.Tensor:
    gen = torch.Generator().manual_seed(3)
    theta = theta0 + 0.2 * torch.randn(b, 7, generator=gen, dtype=F64)
    dtheta = torch.randn(b, 7, generator=gen, dtype=F64)
    return torch.cat((theta, dtheta, torch.full((b, 1), 0.1, dtype=F64), torch.zeros(b, 1)), -1)


@pytest.mark.parametrize("name", ["iiwa14_control", "iiwa14_control_elbow"])
def test_the_loop_computes_the_frames_once_and_its_rhs_is_unchanged(name, monkeypatch):
    shared, own, theta0 = _controllers(name)
    assert shared.shares_frames and not own.shares_frames
    y = _states(theta0, 8)
    calls = []
    frames = shared.dynamics.frames
    monkeypatch.setattr(shared.dynamics, "frames", lambda t: calls.append(1) or frames(t))
    new = shared.rhs(0.0, y)
    assert len(calls) == 1  # one frame pass for the plant and every subsystem's point
    monkeypatch.undo()
    old = own.rhs(0.0, y)
    # θ̈ = M⁻¹(...) of O(10²) rad/s² from points equal to ~1e-16 m: rounding of the solve
    torch.testing.assert_close(new, old, rtol=1e-12, atol=1e-12)
    theta, dtheta, q = shared.split(y)
    for a, b in zip(shared.evaluate(theta, dtheta, q), own.evaluate(theta, dtheta, q)):
        torch.testing.assert_close(a, b, rtol=1e-12, atol=1e-11)


def test_the_trajectory_is_unchanged_at_fixed_steps():
    # fixed-step RK4: the config's adaptive runs (rodas3, also dopri5) move by 1e-6–1e-5 rad
    # over 1–3 s from a one-ulp change (a 1e-15 relative change of θ(0) does the same, measured),
    # so the comparison that resolves the frames' rounding is at fixed steps
    shared, own, theta0 = _controllers("iiwa14_control")
    rk4 = ODE_INTEGRATORS["rk4"](dt=1e-3)
    runs = [
        simulate_batch(c, theta0, torch.tensor([0.1], dtype=F64), rk4, ControlOptions(t_final=0.2))
        for c in (shared, own)
    ]
    assert runs[0].element(0).steps == runs[1].element(0).steps == 200
    # 200 steps of the same rhs to rounding: ~1e-15 rad measured
    torch.testing.assert_close(
        runs[0].element(0).theta, runs[1].element(0).theta, rtol=0, atol=1e-12
    )
