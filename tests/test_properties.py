"""Property tests (hypothesis) of the numerics the API composes: forward kinematics and Jacobians
against finite differences and pytorch-kinematics, SO(3) exp/log, the output function (24) and its
inverse, and batched = looped for the networks and for generation.

Each tolerance says why it is that number; ``max_examples`` is kept small so that the module runs
in seconds, ``deadline=None`` because the first example of a kind pays its imports.
"""

from __future__ import annotations

import math

import pytest
import torch
from conftest import TABLE2
from hypothesis import given, settings
from hypothesis import strategies as st

import vanet
from vanet.arms import rotations
from vanet.generation import output, output_inverse

F64 = torch.float64
EPS = torch.finfo(F64).eps
FAST = settings(max_examples=40, deadline=None)
SLOW = settings(max_examples=8, deadline=None)

ARM = vanet.PlanarArm(TABLE2)  # five 0.4 m links
ORIENTED = vanet.PlanarArm(TABLE2, orientation=True)
EE = vanet.VirtualPoint(5)

angles = st.floats(-math.pi, math.pi, allow_nan=False, allow_infinity=False)
postures = st.lists(angles, min_size=5, max_size=5).map(lambda v: torch.tensor([v], dtype=F64))
points = st.builds(
    vanet.VirtualPoint,
    st.integers(1, 5),
    st.floats(0.05, 1.0, allow_nan=False),
)


def central_difference(f, theta: torch.Tensor, h: float) -> torch.Tensor:
    """∂f/∂θ by central differences, (1, m) -> (1, *out, m)."""
    cols = []
    for j in range(theta.shape[-1]):
        step = torch.zeros_like(theta)
        step[0, j] = h
        cols.append((f(theta + step) - f(theta - step)) / (2 * h))
    return torch.stack(cols, -1)


# Central differences with h = 1e-5 on points within 2 m of the base: the rounding error is about
# 2 ε |X| / (2 h) ≈ 4.4e-11 and the truncation h²/6 |X'''| ≈ 3.3e-11 (|X'''| <= Σ l = 2 m), so
# 1e-9 is an order above both.
H, FD_TOL = 1e-5, 1e-9


@FAST
@given(theta=postures, chosen=st.lists(points, min_size=1, max_size=4))
def test_planar_jacobians_equal_finite_differences(theta, chosen):
    for arm in (ARM, ORIENTED):
        _, jac = arm.points_and_jacobian(theta, chosen)
        fd = central_difference(lambda t, arm=arm: arm.points(t, chosen), theta, H)
        torch.testing.assert_close(jac, fd, rtol=0, atol=FD_TOL)


@FAST
@given(theta=postures, chosen=st.lists(points, min_size=1, max_size=4))
def test_network_jacobians_equal_finite_differences(theta, chosen):
    """The closed forms of the exact and Fig. 5 networks (what generation and control call)."""
    gen = torch.Generator().manual_seed(0)
    nets = [
        vanet.ExactNetwork(ARM, chosen),
        vanet.RecursiveNetwork(chosen, 5, 2, generator=gen),
        vanet.CumulativeNetwork(chosen, 5, 2, generator=gen),
    ]
    for net in nets:
        _, jac = net.points_and_jacobian(theta)
        with torch.no_grad():
            fd = central_difference(net, theta, H)
        torch.testing.assert_close(jac, fd, rtol=0, atol=FD_TOL)  # weights in [0, 1): |X| <= 5 m


@pytest.fixture(scope="module")
def chains():
    """The planar arm and the iiwa14 through pytorch-kinematics' URDF parser."""
    planar = vanet.ChainArm.from_urdf("planar5.urdf", planar=True)
    return planar, vanet.ChainArm.from_urdf("iiwa14.urdf")


@SLOW
@given(theta=postures, chosen=st.lists(points, min_size=1, max_size=3))
def test_the_urdf_chain_equals_the_analytic_arm(chains, theta, chosen):
    """Two independent kinematics of Fig. 1's arm: eqs. (20)/(21) and the URDF's transforms
    (float64 origins): agreement to a few ε of the 2 m reach (measured 2e-16)."""
    planar, _ = chains
    x, jac = ARM.points_and_jacobian(theta, chosen)
    torch.testing.assert_close(planar.points(theta, chosen), x, rtol=0, atol=1e-14)
    torch.testing.assert_close(planar.jacobian(theta, chosen), jac, rtol=0, atol=1e-14)


@SLOW
@given(theta=st.lists(st.floats(-2.0, 2.0), min_size=7, max_size=7))
def test_the_iiwas_jacobian_equals_pytorch_kinematics(chains, theta):
    """vanet's closed-form geometric Jacobian of the flange against pytorch-kinematics' own
    ``chain.jacobian`` (both float64; the same frames, different arithmetic: 1e-12 is ~4500 ε
    of a 1.3 m reach, far below any use and above the products' rounding)."""
    _, iiwa = chains
    th = torch.tensor([theta], dtype=F64)
    ours = iiwa.geometric_jacobian(th, [vanet.VirtualPoint(7)])[:, 0]  # (1, 6, 7)
    theirs = iiwa.chain.jacobian(th)  # (1, 6, 7), rows (v, ω) of the end frame
    torch.testing.assert_close(ours, theirs, rtol=0, atol=1e-12)
    fd = central_difference(lambda t: iiwa.points(t, [vanet.VirtualPoint(7)])[:, 0], th, H)
    torch.testing.assert_close(ours[:, :3], fd, rtol=0, atol=FD_TOL)


rotation_vectors = st.lists(st.floats(-1.0, 1.0), min_size=3, max_size=3).filter(
    lambda v: 1e-6 < math.sqrt(sum(x * x for x in v))
)


@FAST
@given(direction=rotation_vectors, angle=st.floats(0.0, math.pi - 1e-2))
def test_so3_log_inverts_exp(direction, angle):
    """log(exp φ) = φ on the principal branch |φ| < π. The log divides by sin|φ| >= sin(0.01):
    its rounding is at most ~10 ε / 0.01 ≈ 2e-13; 1e-12 leaves a factor 5."""
    axis = torch.tensor(direction, dtype=F64)
    phi = angle * axis / axis.norm()
    r = rotations.exp(phi)
    torch.testing.assert_close(r.mT @ r, torch.eye(3, dtype=F64), rtol=0, atol=8 * EPS)
    torch.testing.assert_close(rotations.log(r), phi, rtol=0, atol=1e-12)


@FAST
@given(seed=st.integers(0, 2**31 - 1))
def test_so3_exp_inverts_log(seed):
    """exp(log R) = R for any rotation, π included (a few ε per entry; 1e-13 ≈ 450 ε covers the
    near-π branch, where log is computed from R + Rᵀ)."""
    r = rotations.random(16, torch.Generator().manual_seed(seed))
    torch.testing.assert_close(rotations.exp(rotations.log(r)), r, rtol=0, atol=1e-13)
    assert bool((rotations.angle(r) <= math.pi).all())


limits = st.tuples(st.floats(-4.0, 4.0), st.floats(1e-3, 6.0)).map(lambda t: (t[0], t[0] + t[1]))


@FAST
@given(
    bounds=st.lists(limits, min_size=1, max_size=4),
    u=st.lists(st.floats(-1e3, 1e3), min_size=4, max_size=4),
)
def test_the_output_function_keeps_the_limits_and_its_inverse_is_one(bounds, u):
    """(25): θ = g(u) lies within the limits for every u, exactly (no rounding past a limit);
    g(g⁻¹(θ)) = θ: one sin and one asin on 2(θ - θ_min)/r - 1, an error of a few ε times the
    magnitudes (|θ|, r <= 10): 64 ε."""
    lim = torch.tensor(bounds, dtype=F64)
    m = lim.shape[0]
    theta = output(torch.tensor([u[:m]], dtype=F64), lim)
    assert bool((theta >= lim[:, 0]).all() and (theta <= lim[:, 1]).all())
    back = output(output_inverse(theta, lim), lim)
    torch.testing.assert_close(back, theta, rtol=0, atol=64 * EPS * 10)
    assert bool((output_inverse(theta, lim).abs() <= math.pi / 2).all())


@FAST
@given(theta=st.lists(postures, min_size=2, max_size=6))
def test_networks_batched_equal_looped(theta):
    """Bitwise for the exact and Fig. 5 networks: a batch element's points and Jacobian are the
    ones it has alone (one product per element). The Fig. 3 network's hand back-propagation
    multiplies (B l, width) by (width, m), which the BLAS blocks differently for different B: its
    Jacobian agrees to a few ulp of entries below 1 (measured 2 ε), 16 ε allowed."""
    batch = torch.cat(theta)
    gen = torch.Generator().manual_seed(1)
    chosen = [vanet.VirtualPoint.joint(3), vanet.VirtualPoint(4, 0.5), EE]
    nets = [
        vanet.ExactNetwork(ARM, chosen),
        vanet.RecursiveNetwork(chosen, 5, 2, generator=gen),
        vanet.MLPNetwork(chosen, 5, 2, hidden=(8,), generator=gen),
    ]
    for net in nets:
        x, jac = net.points_and_jacobian(batch)
        for b, th in enumerate(theta):
            xb, jb = net.points_and_jacobian(th)
            if net.kind == "mlp":
                torch.testing.assert_close(x[b : b + 1], xb, rtol=0, atol=16 * EPS)
                torch.testing.assert_close(jac[b : b + 1], jb, rtol=0, atol=16 * EPS)
            else:
                assert torch.equal(x[b : b + 1], xb) and torch.equal(jac[b : b + 1], jb), net.kind


@SLOW
@given(reach=st.lists(postures, min_size=2, max_size=3))
def test_generation_batched_equals_looped(reach):
    """Bitwise: the motion to each goal of a batch is the motion to that goal alone (each
    element has its own step size and stops on its own). The goals are the end-effector's
    positions at random postures, so reachable. The eager loop, the reference: under ``auto`` a
    batch may run on the batch kernel and one goal on the single-row kernel, whose sin and cos
    differ in the last bit (vectorized against libm's; tests/test_flow_compiled.py holds those
    to the eager loop's response to rounding)."""
    goals = torch.cat([ARM.points(th, [EE])[:, 0] for th in reach])
    planner = [vanet.GoalPlanner((-0.2, 0.6))]
    solver = vanet.SolverConfig(lambda0=10.0, backend="eager")
    batch = vanet.generate(ARM, [EE], planner, [0.3] * 5, goals=goals, solver=solver)
    for b in range(goals.shape[0]):
        alone = vanet.generate(ARM, [EE], planner, [0.3] * 5, goals=goals[b : b + 1], solver=solver)
        one = batch.element(b)
        assert one.status == alone.status
        assert all(torch.equal(one.data[k], alone.data[k]) for k in one.data)
