"""Closed-form points and Jacobians of every network kind against autograd and finite differences."""

from __future__ import annotations

import math

import pytest
import torch
from conftest import TABLE2

from vanet.arms import PlanarArm
from vanet.arms.chain import ChainArm
from vanet.arms.virtual import VirtualPoint
from vanet.errors import ArmError
from vanet.networks import (
    CumulativeNetwork,
    ExactNetwork,
    KinematicsNetwork,
    MLPNetwork,
    RecursiveNetwork,
    SpatialNetwork,
)

PLANAR_POINTS = [
    VirtualPoint(5),
    VirtualPoint.midpoint(3),
    VirtualPoint.joint(2),
    VirtualPoint(1, 0.2),
    VirtualPoint.joint(5),
]
IIWA_POINTS = [VirtualPoint(7), VirtualPoint.joint(4), VirtualPoint(2, 0.3), VirtualPoint(1, 0.25)]
#: Every output here and its third derivatives along any θ_j stay below this [m]: Σ |C_ik| of the
#: sinusoidal forms (2 m for the 0.4 m links, <= 5 m for Fig. 5's weights in [0, 1]), the iiwa's
#: reach (1.3 m), 7 random offsets in [0, 1)^3 (< 7 √3 m); the sigmoid network's outputs and
#: derivatives are products of weights below 1 and of σ', σ'', σ''' (<= 1/4, 1/10, 1/8).
REACH = 20.0
EPS64 = torch.finfo(torch.float64).eps


class UserNetwork(KinematicsNetwork):
    """A network vanet knows nothing about: only ``forward``, so the generic path serves it."""

    def __init__(self):
        super().__init__([VirtualPoint(3), VirtualPoint(2)], 3, 2)

    def forward(self, theta):
        a, b, c = theta.unbind(-1)
        first = torch.stack((a.sin() * b + c**3, (a * b * c).cos()), -1)
        second = torch.stack((torch.tanh(b - c), a**2 * c.exp()), -1)
        return torch.stack((first, second), 1)


@pytest.fixture(scope="module")
def chains():
    """The planar URDF chain (with and without its link angle) and the iiwa 14 (one build)."""
    return {
        "planar": ChainArm.from_urdf("planar5.urdf", links=TABLE2),
        "planar-angle": ChainArm.from_urdf("planar5.urdf", links=TABLE2, orientation=True),
        "iiwa": ChainArm.from_urdf("iiwa14.urdf", planar=False),
    }


def build(kind: str, chains, dtype=torch.float64) -> KinematicsNetwork:
    gen = torch.Generator().manual_seed(14)
    if kind == "exact-planar":
        return ExactNetwork(PlanarArm(TABLE2), PLANAR_POINTS)
    if kind == "exact-planar-angle":
        return ExactNetwork(PlanarArm(TABLE2, orientation=True), PLANAR_POINTS)
    if kind == "exact-chain":
        return ExactNetwork(chains["planar"], PLANAR_POINTS)
    if kind == "exact-chain-angle":
        return ExactNetwork(chains["planar-angle"], PLANAR_POINTS)
    if kind == "exact-iiwa":
        return ExactNetwork(chains["iiwa"], IIWA_POINTS)
    if kind == "spatial":
        return SpatialNetwork(chains["iiwa"], IIWA_POINTS, generator=gen)
    if kind == "cumulative":
        return CumulativeNetwork(PLANAR_POINTS, 5, generator=gen, dtype=dtype)
    if kind == "recursive":
        return RecursiveNetwork(PLANAR_POINTS, 5, generator=gen, dtype=dtype)
    if kind == "mlp":
        return MLPNetwork(PLANAR_POINTS, 5, 2, hidden=(7, 5), generator=gen, dtype=dtype)
    if kind == "mlp-one-layer":
        domain = torch.tensor([[-math.pi, math.pi]] * 4 + [[-1.0, 2.0]])
        return MLPNetwork(PLANAR_POINTS[:2], 5, 3, (6,), domain, generator=gen, dtype=dtype)
    assert kind == "user"
    return UserNetwork()


KINDS = [
    "exact-planar",
    "exact-planar-angle",
    "exact-chain",
    "exact-chain-angle",
    "exact-iiwa",
    "spatial",
    "cumulative",
    "recursive",
    "mlp",
    "mlp-one-layer",
    "user",
]


def postures(net: KinematicsNetwork, count: int, seed: int = 0) -> torch.Tensor:
    gen = torch.Generator().manual_seed(seed)
    return (2 * torch.rand(count, net.n_joints, generator=gen, dtype=torch.float64) - 1) * 2.5


def autograd_jacobian(net: KinematicsNetwork, theta: torch.Tensor) -> torch.Tensor:
    """(B, n, l, m) by torch.autograd.functional.jacobian, one posture at a time."""
    return torch.stack(
        [torch.autograd.functional.jacobian(lambda t: net(t[None])[0], row) for row in theta]
    )


@pytest.mark.parametrize("kind", KINDS)
def test_closed_form_equals_autograd(kind, chains):
    net = build(kind, chains)
    theta = postures(net, 5)
    points, jac = net.points_and_jacobian(theta)
    generic = KinematicsNetwork.points_and_jacobian(net, theta)
    reference = autograd_jacobian(net, theta)
    assert jac.shape == (5, net.n_points, net.task_dim, net.n_joints)
    # 1e-12 (the bound): sums of at most ~10 terms below 20 m regrouped cost ~1e-14.
    for p, j in ((points, jac), generic):
        torch.testing.assert_close(p, net(theta), rtol=0, atol=1e-12)
        torch.testing.assert_close(j, reference, rtol=0, atol=1e-12)


@pytest.mark.parametrize("kind", KINDS)
def test_closed_form_equals_central_differences(kind, chains):
    net = build(kind, chains)
    theta = postures(net, 3, seed=1)
    _, jac = net.points_and_jacobian(theta)
    h = 1e-5
    eye = torch.eye(net.n_joints, dtype=theta.dtype)
    with torch.no_grad():
        fd = torch.stack([(net(theta + h * e) - net(theta - h * e)) / (2 * h) for e in eye], dim=-1)
    # Truncation h²/6 |f'''| plus rounding of the two evaluations (a few ε |f| / h each).
    tol = REACH * (h**2 / 6 + 4 * EPS64 / h)
    torch.testing.assert_close(jac, fd, rtol=0, atol=tol)


class _Points(torch.autograd.Function):
    """The points with the closed-form Jacobian as their derivative, for gradcheck."""

    @staticmethod
    def forward(ctx, theta, net):
        points, jac = net.points_and_jacobian(theta)
        ctx.save_for_backward(jac)
        return points

    @staticmethod
    def backward(ctx, grad):
        (jac,) = ctx.saved_tensors
        return torch.einsum("bnl,bnlm->bm", grad, jac), None


@pytest.mark.parametrize("kind", KINDS)
def test_gradcheck_of_the_closed_form(kind, chains):
    net = build(kind, chains)
    theta = postures(net, 2, seed=2).requires_grad_()
    # gradcheck's central differences with its default step; 1e-7 as in tests/test_networks.py.
    assert torch.autograd.gradcheck(lambda t: _Points.apply(t, net), (theta,), eps=1e-6, atol=1e-7)


@pytest.mark.parametrize("kind", KINDS)
def test_batched_equals_looped(kind, chains):
    net = build(kind, chains)
    theta = postures(net, 9, seed=3)
    points, jac = net.points_and_jacobian(theta)
    rows = [net.points_and_jacobian(t[None]) for t in theta]
    # 1e-14: one matrix product over 9 rows may block its sums differently from 9 single rows.
    torch.testing.assert_close(points, torch.cat([p for p, _ in rows]), rtol=0, atol=1e-14)
    torch.testing.assert_close(jac, torch.cat([j for _, j in rows]), rtol=0, atol=1e-14)


@pytest.mark.parametrize("kind", KINDS)
def test_float32_follows_theta(kind, chains):
    net = build(kind, chains)
    theta = postures(net, 4, seed=4)
    points, jac = net.points_and_jacobian(theta.float())
    assert points.dtype == jac.dtype == torch.float32
    ref_points, ref_jac = net.points_and_jacobian(theta)
    # float32: ε = 1.2e-7 relative on values up to 20 m, over ~10 accumulated terms.
    tol = 10 * REACH * torch.finfo(torch.float32).eps
    torch.testing.assert_close(points.double(), ref_points, rtol=0, atol=tol)
    torch.testing.assert_close(jac.double(), ref_jac, rtol=0, atol=tol)


@pytest.mark.parametrize("kind", ["cumulative", "recursive", "mlp"])
def test_float32_weights(kind, chains):
    net = build(kind, chains, dtype=torch.float32)
    theta = postures(net, 3, seed=5).float()
    points, jac = net.points_and_jacobian(theta)
    assert points.dtype == jac.dtype == torch.float32
    # float32 weights and postures on both sides: a few ε of 20 m (see test_float32_follows_theta).
    tol = 10 * REACH * torch.finfo(torch.float32).eps
    torch.testing.assert_close(points, net(theta), rtol=0, atol=tol)
    torch.testing.assert_close(jac, autograd_jacobian(net, theta), rtol=0, atol=tol)


DEVICES = ["cpu"] + (["cuda"] if torch.cuda.is_available() else [])


@pytest.mark.parametrize("device", DEVICES)
@pytest.mark.parametrize("kind", KINDS)
def test_results_stay_on_the_device_and_need_no_grad(kind, device, chains):
    net = build(kind, chains).to(device)
    theta = postures(net, 3, seed=6).to(device)
    for th in (theta, theta.clone().requires_grad_()):
        points, jac = net.points_and_jacobian(th)
        assert points.device == jac.device == th.device
        assert not points.requires_grad and not jac.requires_grad
    with torch.inference_mode():
        points_inf, jac_inf = net.points_and_jacobian(theta.clone())
    torch.testing.assert_close(jac_inf, jac, rtol=0, atol=0)  # the same computation
    assert not theta.requires_grad


@pytest.mark.parametrize("kind", ["cumulative", "recursive", "mlp", "spatial"])
def test_trainable_networks_see_their_current_weights(kind, chains):
    net = build(kind, chains)
    theta = postures(net, 3, seed=7)
    net.points_and_jacobian(theta)  # whatever it keeps from the first call
    with torch.no_grad():
        for p in net.parameters():
            p.mul_(1.5).add_(0.1)
    points, jac = net.points_and_jacobian(theta)
    # 1e-12: as test_closed_form_equals_autograd, at the changed weights.
    torch.testing.assert_close(points, net(theta), rtol=0, atol=1e-12)
    torch.testing.assert_close(jac, autograd_jacobian(net, theta), rtol=0, atol=1e-12)


def test_fig5_at_the_link_lengths_has_the_arms_jacobian(chains):
    arm = PlanarArm(TABLE2)
    theta = postures(build("cumulative", chains), 4, seed=8)
    for cls in (CumulativeNetwork, RecursiveNetwork):
        net = cls(PLANAR_POINTS, 5)
        net.set_link_lengths(arm.lengths())
        _, jac = net.points_and_jacobian(theta)
        # 1e-12: the same sums, the arm's Jacobian from rotated differences of positions.
        torch.testing.assert_close(jac, arm.jacobian(theta, PLANAR_POINTS), rtol=0, atol=1e-12)


@pytest.mark.parametrize("kind", [k for k in KINDS if k != "user"])  # a user's checks its own
def test_wrong_shape_is_refused(kind, chains):
    net = build(kind, chains)
    with pytest.raises(ArmError, match="theta must have shape"):
        net.points_and_jacobian(torch.zeros(2, net.n_joints + 1, dtype=torch.float64))


def test_a_point_beyond_the_chain_is_refused():
    with pytest.raises(ArmError, match="outside the 5-link chain"):  # when built, not when used
        ExactNetwork(PlanarArm(TABLE2), [VirtualPoint(6)])
