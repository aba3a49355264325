"""The Fig. 3 and Fig. 5 networks: exact kinematics at the link lengths, input gradients, select."""

from __future__ import annotations

import math

import pytest
import torch
from conftest import TABLE1, TABLE2

from vanet.arms import PlanarArm
from vanet.arms.virtual import VirtualPoint
from vanet.errors import ArmError
from vanet.networks import NETWORKS, CumulativeNetwork, MLPNetwork, RecursiveNetwork

PAPER = [VirtualPoint.joint(j) for j in range(2, 6)] + [VirtualPoint(5)]
# Fig. 8(c)'s set (midpoints and joints 2..5 and the end), shuffled, plus a point at 0.2 of link 3.
MIXED = [
    VirtualPoint(5),
    VirtualPoint.midpoint(3),
    VirtualPoint.joint(2),
    VirtualPoint.midpoint(1),
    VirtualPoint(3, 0.2),
    VirtualPoint.joint(4),
    VirtualPoint.midpoint(5),
    VirtualPoint.joint(3),
    VirtualPoint.midpoint(2),
    VirtualPoint.midpoint(4),
    VirtualPoint.joint(5),
]
FIG5 = [CumulativeNetwork, RecursiveNetwork]


def make(cls, points, m, gen):
    if cls is MLPNetwork:
        return MLPNetwork(points, m, 2, hidden=(7, 5), generator=gen)
    return cls(points, m, generator=gen)


def postures(gen, m, count=64):
    return (2 * torch.rand(count, m, generator=gen, dtype=torch.float64) - 1) * math.pi


@pytest.mark.parametrize("cls", FIG5)
@pytest.mark.parametrize(
    ("links", "points"),
    [(TABLE2, PAPER), (TABLE2, MIXED), (TABLE1, [VirtualPoint(3), VirtualPoint.midpoint(2)])],
    ids=["paper", "midpoints", "table1"],
)
def test_fig5_at_the_link_lengths_is_the_exact_kinematics(cls, links, points, gen):
    arm = PlanarArm(links)
    net = cls(points, arm.n_joints, generator=gen)
    net.set_link_lengths(arm.lengths())
    theta = postures(gen, arm.n_joints)
    # 1e-12 (issue 3): the same sums of at most m terms below 3 m, only grouped differently.
    torch.testing.assert_close(net(theta), arm.points(theta, points), rtol=0, atol=1e-12)
    learned = net.learned_link_lengths()
    for i, p in enumerate(points):
        # Exact: each estimate is w / a with w = a l_k, or a sum of shares of l_k.
        torch.testing.assert_close(
            learned[i, : p.link], arm.lengths()[: p.link], rtol=0, atol=1e-15
        )
        assert learned[i, p.link :].isnan().all()


def test_weights_are_link_lengths_or_their_shares(planar5):
    a = CumulativeNetwork(PAPER, 5)
    b = RecursiveNetwork(PAPER, 5)
    assert a.weight.numel() == 15 and b.weight.numel() == 5  # m(m+1)/2 own weights vs one per link
    mid = RecursiveNetwork([VirtualPoint.midpoint(2), VirtualPoint.joint(3)], 5)
    # Base -> link 2 @ 0.5: all of link 1, half of link 2; then the other half of link 2.
    assert mid.weight_names == ("link2@0.5/link1", "link2@0.5/link2", "joint3/link2")
    mid.set_link_lengths(torch.tensor([0.3, 0.8, 1.0, 1.0, 1.0], dtype=torch.float64))
    assert mid.weight.tolist() == [0.3, 0.4, 0.4]


def test_fig5b_shares_each_link_weight_among_all_later_points(gen):
    """∂E_v/∂w_k of Fig. 5(b) is the sum over points i >= k of Fig. 5(a)'s ∂E_v/∂w^i_k."""
    a = CumulativeNetwork(PAPER, 5, generator=gen)
    b = RecursiveNetwork(PAPER, 5, generator=gen)
    with torch.no_grad():  # the same values: w^i_k = w_k for every subsystem i
        a.weight.copy_(b.weight[a.weight_link - 1])
    theta = postures(gen, 5)
    target = PlanarArm(TABLE2).points(theta, PAPER)
    for net in (a, b):
        (0.5 * (net(theta) - target).pow(2).sum()).backward()
    summed = torch.zeros(5, dtype=torch.float64).index_add(0, a.weight_link - 1, a.weight.grad)
    # 1e-12: sums of 64 x 5 products of O(1) terms, in a different order.
    torch.testing.assert_close(b.weight.grad, summed, rtol=0, atol=1e-12)


@pytest.mark.parametrize("cls", [*FIG5, MLPNetwork])
def test_input_gradients_match_finite_differences(cls, gen):
    net = make(cls, MIXED if cls is not MLPNetwork else PAPER, 5, gen)
    theta = postures(gen, 5, count=4).requires_grad_()
    assert torch.autograd.gradcheck(net, (theta,), eps=1e-6, atol=1e-7)  # central differences


@pytest.mark.parametrize("cls", FIG5)
def test_input_jacobian_at_the_link_lengths_is_the_arms(cls, gen, planar5):
    net = cls(MIXED, 5)
    net.set_link_lengths(planar5.lengths())
    theta = postures(gen, 5, count=3)
    jac = torch.stack(
        [torch.autograd.functional.jacobian(net, t[None])[0, :, :, 0] for t in theta]
    )  # (B, n, l, m)
    # 1e-12: the analytic Jacobian (rotated differences of positions) vs autograd of (20)-(23).
    torch.testing.assert_close(jac, planar5.jacobian(theta, MIXED), rtol=0, atol=1e-12)


@pytest.mark.parametrize("cls", [*FIG5, MLPNetwork])
@pytest.mark.parametrize("indices", [[4, 1], [0], [2, 2, 3]])
def test_select_holds_only_those_subsystems(cls, indices, gen):
    points = PAPER if cls is MLPNetwork else MIXED
    net = make(cls, points, 5, gen)
    part = net.select(indices)
    assert part.points == tuple(points[i] for i in indices)
    theta = postures(gen, 5)
    # 1e-14: Fig. 5(b)'s selected weights are sums of the original ones; regrouping up to 11
    # terms of outputs up to ~5 m (random weights in [0, 1]) costs a few ulps of 8.9e-16.
    torch.testing.assert_close(part(theta), net(theta)[:, indices], rtol=0, atol=1e-14)
    if cls is not MLPNetwork:
        n_links = [points[i].link for i in indices]
        full, sub = net.learned_link_lengths()[indices], part.learned_link_lengths()
        for row, k in enumerate(n_links):
            torch.testing.assert_close(sub[row, :k], full[row, :k], rtol=0, atol=1e-15)


@pytest.mark.parametrize("cls", [*FIG5, MLPNetwork])
def test_select_of_a_frozen_network_stays_frozen(cls, gen):
    net = make(cls, PAPER, 5, gen).requires_grad_(False).eval()
    part = net.select([3])
    assert not part.training and not any(p.requires_grad for p in part.parameters())


@pytest.mark.parametrize("cls", [*FIG5, MLPNetwork])
def test_batched_equals_looped(cls, gen):
    net = make(cls, PAPER, 5, gen)
    theta = postures(gen, 5, count=9)
    looped = torch.cat([net(t[None]) for t in theta])
    # 1e-15: a batched matrix product may block its sums differently from a single row.
    torch.testing.assert_close(net(theta), looped, rtol=0, atol=1e-15)


@pytest.mark.parametrize("cls", [*FIG5, MLPNetwork])
def test_dtype_follows_the_weights(cls, gen):
    net = cls(PAPER, 5, 2, dtype=torch.float32) if cls is not MLPNetwork else None
    net = net or MLPNetwork(PAPER, 5, 2, hidden=(4,), dtype=torch.float32)
    out = net(postures(gen, 5).float())
    assert out.dtype == torch.float32 and out.shape == (64, 5, 2)


def test_registry_names_the_networks():
    for kind, cls in (
        ("mlp", MLPNetwork),
        ("cumulative", CumulativeNetwork),
        ("recursive", RecursiveNetwork),
    ):
        assert NETWORKS[kind] is cls and cls.kind == kind


@pytest.mark.parametrize("cls", FIG5)
def test_fig5_refuses_what_it_cannot_represent(cls):
    with pytest.raises(ArmError, match=r"planar positions \(l = 2\), got l = 3"):
        cls(PAPER, 5, task_dim=3)
    with pytest.raises(ArmError, match="outside the 3-link chain"):
        cls(PAPER, 3)
    with pytest.raises(ArmError, match=r"theta must have shape \(B, 5\)"):
        cls(PAPER, 5)(torch.zeros(2, 4, dtype=torch.float64))
