"""Planar-arm kinematics, eqs. (20)-(23): closed forms, Jacobians, and the URDF backend."""

from __future__ import annotations

import math

import pytest
import torch
from conftest import TABLE1, TABLE2

from vanet.arms import Link, PlanarArm
from vanet.arms.chain import ChainArm
from vanet.arms.urdf import planar_urdf
from vanet.arms.virtual import VirtualPoint
from vanet.errors import ArmError


def all_points(m: int) -> tuple[VirtualPoint, ...]:
    """Every joint 2..m, the end-effector, every link midpoint and an odd fraction."""
    joints = tuple(VirtualPoint(k, 1.0) for k in range(1, m + 1))
    mids = tuple(VirtualPoint.midpoint(k) for k in range(1, m + 1))
    return joints + mids + (VirtualPoint(m, 0.3),)


def random_theta(gen: torch.Generator, b: int, m: int, dtype=torch.float64) -> torch.Tensor:
    return ((torch.rand(b, m, generator=gen, dtype=torch.float64) * 2 - 1) * math.pi).to(dtype)


def wrap(a: torch.Tensor) -> torch.Tensor:
    return torch.remainder(a + math.pi, 2 * math.pi) - math.pi


def test_points_match_eqs_20_21_written_out(planar5, gen):
    theta = random_theta(gen, 7, 5)
    pts = tuple(VirtualPoint(i) for i in range(1, 6))
    x = planar5.points(theta, pts)
    for i in range(1, 6):  # eq. (20)/(21): x^i = Σ_{j<=i} l_j cos(Σ_{k<=j} θ_k)
        phi = [theta[:, :j].sum(-1) for j in range(1, i + 1)]
        xi = sum(0.4 * p.cos() for p in phi)
        yi = sum(0.4 * p.sin() for p in phi)
        torch.testing.assert_close(x[:, i - 1, 0], xi, rtol=0, atol=1e-15)
        torch.testing.assert_close(x[:, i - 1, 1], yi, rtol=0, atol=1e-15)


def test_recursive_form_eqs_22_23(planar3, gen):
    theta = random_theta(gen, 5, 3)
    joints = planar3.joint_positions(theta)
    phi = theta.cumsum(-1)
    for i in range(1, 4):  # x^i = x^{i-1} + l_i cos(φ_i)
        step = TABLE1[i - 1].length * torch.stack((phi[:, i - 1].cos(), phi[:, i - 1].sin()), -1)
        torch.testing.assert_close(joints[:, i], joints[:, i - 1] + step, rtol=0, atol=1e-15)


def test_known_posture():
    arm = PlanarArm.uniform(2, 1.0)
    x = arm.points(
        torch.tensor([[math.pi / 2, -math.pi / 2]], dtype=torch.float64), [VirtualPoint(2)]
    )
    torch.testing.assert_close(x[0, 0], torch.tensor([1.0, 1.0], dtype=torch.float64))


@pytest.mark.parametrize("orientation", [False, True])
@pytest.mark.parametrize("links", [TABLE1, TABLE2], ids=["table1", "table2"])
def test_jacobian_equals_autograd_and_central_differences(links, orientation, gen):
    arm = PlanarArm(links, orientation=orientation)
    pts = all_points(len(links))
    theta = random_theta(gen, 4, len(links))
    jac = arm.jacobian(theta, pts)
    for b in range(theta.shape[0]):
        auto = torch.autograd.functional.jacobian(lambda t: arm.points(t[None], pts)[0], theta[b])
        torch.testing.assert_close(jac[b], auto, rtol=0, atol=1e-13)  # both exact up to rounding
        h = 1e-6
        fd = torch.stack(
            [
                (
                    arm.points((theta[b] + h * e)[None], pts)[0]
                    - arm.points((theta[b] - h * e)[None], pts)[0]
                )
                / (2 * h)
                for e in torch.eye(len(links), dtype=torch.float64)
            ],
            dim=-1,
        )
        # central differences: truncation O(h^2 |X'''|) ~ 1e-12, rounding ~ 1e-16 / h = 1e-10
        torch.testing.assert_close(jac[b], fd, rtol=0, atol=1e-8)


@pytest.mark.parametrize(
    "name,links",
    [("planar3_table1.urdf", TABLE1), ("planar5.urdf", TABLE2)],
    ids=["table1", "table2"],
)
@pytest.mark.parametrize("orientation", [False, True])
def test_shipped_urdfs_equal_analytic(name, links, orientation, gen):
    analytic = PlanarArm(links, orientation=orientation)
    chain = ChainArm.from_urdf(name, links=links, orientation=orientation)
    pts = all_points(len(links))
    theta = random_theta(gen, 16, len(links))
    xa, xc = analytic.points(theta, pts), chain.points(theta, pts)
    if orientation:  # the chain's angle comes from atan2, wrapped to (-π, π]
        xc = torch.cat((xc[..., :2], xa[..., 2:] + wrap(xc[..., 2:] - xa[..., 2:])), -1)
    torch.testing.assert_close(xa, xc, rtol=0, atol=1e-9)  # the bar; seen ~1e-15
    torch.testing.assert_close(
        analytic.jacobian(theta, pts), chain.jacobian(theta, pts), rtol=0, atol=1e-9
    )
    torch.testing.assert_close(chain.limits(), analytic.limits())


def test_random_arm_through_generated_urdf(tmp_path, gen):
    lengths = (torch.rand(7, generator=gen, dtype=torch.float64) + 0.1).tolist()
    links = [Link(L, limits=(-2.0, 2.5)) for L in lengths]
    path = tmp_path / "arm7.urdf"
    path.write_text(planar_urdf(links, "arm7"))
    analytic, chain = PlanarArm(links), ChainArm.from_urdf(path, links=links)
    theta = random_theta(gen, 8, 7)
    pts = all_points(7)
    torch.testing.assert_close(
        analytic.points(theta, pts), chain.points(theta, pts), rtol=0, atol=1e-9
    )
    torch.testing.assert_close(
        chain.lengths(), torch.tensor(lengths, dtype=torch.float64), rtol=0, atol=1e-15
    )


@pytest.mark.parametrize("backend", ["analytic", "urdf"])
def test_batched_equals_loop_and_dtypes(backend, gen):
    arm = (
        PlanarArm(TABLE2)
        if backend == "analytic"
        else ChainArm.from_urdf("planar5.urdf", links=TABLE2)
    )
    pts = all_points(5)
    theta = random_theta(gen, 6, 5)
    batched = arm.points(theta, pts)
    looped = torch.cat([arm.points(theta[b : b + 1], pts) for b in range(6)])
    torch.testing.assert_close(batched, looped, rtol=0, atol=1e-15)
    jb = arm.jacobian(theta, pts)
    jl = torch.cat([arm.jacobian(theta[b : b + 1], pts) for b in range(6)])
    torch.testing.assert_close(jb, jl, rtol=0, atol=1e-15)
    x32 = arm.points(theta.float(), pts)
    assert x32.dtype == torch.float32 and arm.jacobian(theta.float(), pts).dtype == torch.float32
    torch.testing.assert_close(x32.double(), batched, rtol=0, atol=1e-5)  # float32 rounding of ~2 m


def test_bad_shapes_and_points(planar5):
    with pytest.raises(ArmError, match=r"shape \(B, 5\)"):
        planar5.points(torch.zeros(5), [VirtualPoint(1)])
    with pytest.raises(ArmError, match="outside the 5-link chain"):
        planar5.points(torch.zeros(1, 5), [VirtualPoint(6)])
    with pytest.raises(ArmError, match="length must be > 0"):
        Link(0.0)
    with pytest.raises(ArmError, match="min < max"):
        Link(1.0, limits=(1.0, -1.0))
    with pytest.raises(ArmError, match=r"in \(0, 1\]"):
        VirtualPoint(2, 0.0)
    with pytest.raises(ArmError, match="not found"):
        ChainArm.from_urdf("no_such_arm.urdf")
