"""SO(3): exp and log against scipy, their round trip near 0 and π, and the Jacobians of SO(3)."""

from __future__ import annotations

import math

import pytest
import torch
from scipy.spatial.transform import Rotation

from vanet.arms import rotations as so3

F64 = torch.float64


def axes(gen: torch.Generator, n: int) -> torch.Tensor:
    """n random unit vectors, (n, 3)."""
    v = torch.randn(n, 3, generator=gen, dtype=F64)
    return v / v.norm(dim=-1, keepdim=True)


def test_exp_and_log_equal_scipy(gen):
    r = so3.random(500, gen)
    eye = torch.eye(3, dtype=F64)
    # rotations built from normalised quaternions: orthonormal to rounding
    torch.testing.assert_close(r.mT @ r, eye.expand_as(r), rtol=0, atol=1e-14)
    assert (torch.linalg.det(r) > 0).all()
    ref = torch.from_numpy(Rotation.from_matrix(r.numpy()).as_rotvec())
    torch.testing.assert_close(so3.log(r), ref, rtol=0, atol=1e-12)  # two float64 algorithms
    phi = ref
    mat = torch.from_numpy(Rotation.from_rotvec(phi.numpy()).as_matrix())
    torch.testing.assert_close(so3.exp(phi), mat, rtol=0, atol=1e-14)  # Rodrigues, a few ulps
    angles = torch.from_numpy(Rotation.from_matrix(r.numpy()).magnitude())
    torch.testing.assert_close(so3.angle(r), angles, rtol=0, atol=1e-12)


@pytest.mark.parametrize(
    "theta",
    [0.0, 1e-12, 1e-8, 0.99e-4, 1.01e-4, 1e-3, 0.5, 1.999, 2.001, 3.0, math.pi - 1e-6],
)
def test_log_inverts_exp_on_the_principal_branch(theta, gen):
    phi = theta * axes(gen, 64)
    back = so3.log(so3.exp(phi))
    # float64 rounding of the matrix entries (~1e-16) carried through θ/sin θ (<= 1e6 at the
    # angle closest to π here, where the near-π branch keeps it at the rounding level)
    torch.testing.assert_close(back, phi, rtol=0, atol=1e-12)
    torch.testing.assert_close(so3.angle(so3.exp(phi)), phi.norm(dim=-1), rtol=0, atol=1e-12)


def test_log_at_pi_is_a_logarithm_of_norm_pi(gen):
    k = axes(gen, 64)
    r = so3.exp(math.pi * k)
    phi = so3.log(r)
    # at π both ±πk are logarithms: either one, of norm π, mapping back to R
    close = torch.minimum((phi - math.pi * k).norm(dim=-1), (phi + math.pi * k).norm(dim=-1))
    assert close.max() < 1e-12  # the axis from the symmetric part: rounding only
    torch.testing.assert_close(
        phi.norm(dim=-1), torch.full((64,), math.pi, dtype=F64), rtol=0, atol=1e-12
    )
    torch.testing.assert_close(so3.exp(phi), r, rtol=0, atol=1e-14)
    assert torch.isfinite(so3.right_jacobian_inverse(phi)).all()  # finite up to 2π


def test_log_is_continuous_across_its_branches(gen):
    """The three branches (series, regular, near π) meet without a jump."""
    k = axes(gen, 8)
    for edge in (so3.SMALL, so3.NEAR_PI):
        for t in (edge * (1 - 1e-9), edge * (1 + 1e-9)):
            phi = t * k
            torch.testing.assert_close(so3.log(so3.exp(phi)), phi, rtol=0, atol=1e-14)


def test_log_has_finite_gradients_at_the_identity_and_near_pi(gen):
    k = axes(gen, 4)
    for theta in (0.0, 1e-9, math.pi - 1e-3):
        phi = (theta * k).requires_grad_(True)
        grad = torch.autograd.functional.jacobian(lambda p: so3.log(so3.exp(p)).sum(0), phi)
        # d log(exp φ)/dφ = I: a chain of two exact maps
        eye = torch.eye(3, dtype=F64).expand(4, 3, 3)
        torch.testing.assert_close(grad.permute(1, 0, 2), eye, rtol=0, atol=1e-9)


def right_jacobian_by_differences(phi: torch.Tensor, h: float = 1e-6) -> torch.Tensor:
    """Column i: log(exp(φ)ᵀ exp(φ + h e_i)) / h, central (the definition of J_r)."""
    cols = []
    for i in range(3):
        step = torch.zeros(3, dtype=F64)
        step[i] = h
        plus = so3.log(so3.exp(phi).mT @ so3.exp(phi + step))
        minus = so3.log(so3.exp(phi).mT @ so3.exp(phi - step))
        cols.append((plus - minus) / (2 * h))
    return torch.stack(cols, -1)


@pytest.mark.parametrize("theta", [0.0, 1e-6, 0.3, 1.5, 2.5, 3.1])
def test_right_and_left_jacobians(theta, gen):
    phi = theta * axes(gen, 6)
    jr = so3.right_jacobian(phi)
    # central differences with h = 1e-6: truncation h² |J''| ~ 1e-12, rounding 1e-16 / h ~ 1e-10
    torch.testing.assert_close(jr, right_jacobian_by_differences(phi), rtol=0, atol=1e-8)
    # autograd: ∂exp(φ)/∂φ_i = exp(φ) [J_r e_i]×
    dr = torch.autograd.functional.jacobian(lambda p: so3.exp(p).sum(0), phi)  # (3, 3, 6, 3)
    body = so3.vee(so3.exp(phi).mT[:, None] @ dr.permute(2, 3, 0, 1))  # (6, 3, 3): column i
    torch.testing.assert_close(body.mT, jr, rtol=0, atol=1e-13)  # exact chain rules, rounding
    eye = torch.eye(3, dtype=F64).expand_as(jr)
    torch.testing.assert_close(so3.right_jacobian_inverse(phi) @ jr, eye, rtol=0, atol=1e-13)
    torch.testing.assert_close(so3.left_jacobian(phi), so3.exp(phi) @ jr, rtol=0, atol=1e-14)
    torch.testing.assert_close(
        so3.left_jacobian_inverse(phi) @ so3.left_jacobian(phi), eye, rtol=0, atol=1e-13
    )


def test_derivative_of_log_is_the_inverse_right_jacobian(gen):
    """d/dε log(exp(φ) exp(ε e_i)) at ε = 0 is J_r(φ)^{-1} e_i, by autograd through log."""
    phi = torch.tensor([0.4, -1.1, 2.2], dtype=F64)  # |φ| = 2.49 > NEAR_PI: the near-π branch
    for p in (phi, phi / 3, phi * 1e-7):
        grad = torch.autograd.functional.jacobian(
            lambda eps, p=p: so3.log(so3.exp(p) @ so3.exp(eps)), torch.zeros(3, dtype=F64)
        )
        torch.testing.assert_close(grad, so3.right_jacobian_inverse(p), rtol=0, atol=1e-12)


def test_rpy_and_quaternions_equal_scipy(gen):
    rpy = (torch.rand(32, 3, generator=gen, dtype=F64) * 2 - 1) * math.pi
    ref = Rotation.from_euler("xyz", rpy.numpy()).as_matrix()  # extrinsic x, y, z = Rz Ry Rx
    torch.testing.assert_close(so3.from_rpy(rpy), torch.from_numpy(ref), rtol=0, atol=1e-14)
    q = torch.randn(32, 4, generator=gen, dtype=F64)
    ref = Rotation.from_quat(q.numpy()).as_matrix()  # scalar-last, as ROS
    torch.testing.assert_close(so3.from_quaternion(q), torch.from_numpy(ref), rtol=0, atol=1e-14)
    ident = so3.from_quaternion(torch.tensor([0.0, 0.0, 0.0, -2.0], dtype=F64))
    torch.testing.assert_close(ident, torch.eye(3, dtype=F64), rtol=0, atol=0)


def test_hat_and_vee(gen):
    v, w = torch.randn(2, 10, 3, generator=gen, dtype=F64)
    torch.testing.assert_close(
        (so3.hat(v) @ w[..., None])[..., 0], torch.linalg.cross(v, w), rtol=0, atol=1e-15
    )
    torch.testing.assert_close(so3.vee(so3.hat(v)), v, rtol=0, atol=0)


# The formulas as they were before the rewrite for speed (one stack per row of [v]×, the three
# Jacobian coefficients together): the new code must give the same numbers.
def reference_hat(v: torch.Tensor) -> torch.Tensor:
    x, y, z = v.unbind(-1)
    zero = torch.zeros_like(x)
    rows = (
        torch.stack((zero, -z, y), -1),
        torch.stack((z, zero, -x), -1),
        torch.stack((-y, x, zero), -1),
    )
    return torch.stack(rows, -2)


def reference_coefficients(phi: torch.Tensor):
    t2 = (phi * phi).sum(-1)[..., None, None]
    small = t2 < so3.SMALL**2
    t = torch.where(small, torch.ones_like(t2), t2).sqrt()
    big = t2.where(~small, 1)
    a = torch.where(small, 1 - t2 / 6 + t2 * t2 / 120, torch.sin(t) / t)
    alpha = torch.where(small, 0.5 - t2 / 24 + t2 * t2 / 720, (1 - torch.cos(t)) / big)
    gamma = torch.where(small, 1 / 6 - t2 / 120 + t2 * t2 / 5040, (t - torch.sin(t)) / (big * t))
    beta = torch.where(
        small,
        1 / 12 + t2 / 720 + t2 * t2 / 30240,
        1 / big - torch.cos(t / 2) / (2 * t * torch.sin(t / 2)),
    )
    return a, alpha, gamma, beta


def reference_maps(phi: torch.Tensor) -> dict[str, torch.Tensor]:
    """exp, J_r, J_r^{-1}, J_l, J_l^{-1} by the earlier formulas."""
    out = {}
    for sign, side in ((1, "right"), (-1, "left")):
        a, alpha, gamma, beta = reference_coefficients(sign * phi)
        k = reference_hat(sign * phi)
        eye = torch.eye(3, dtype=phi.dtype)
        if sign == 1:
            out["exp"] = eye + a * k + alpha * (k @ k)
        out[side] = eye - alpha * k + gamma * (k @ k)
        out[side + "_inverse"] = eye + 0.5 * k + beta * (k @ k)
    return out


@pytest.mark.parametrize(
    "theta", [0.0, 1e-9, 0.99e-4, 1.01e-4, 1e-3, 0.5, 1.999, 2.001, 3.0, math.pi]
)
def test_maps_give_the_numbers_of_the_earlier_formulas(theta, gen):
    """The rewrite for speed changed the cost, not the arithmetic: equal to 1e-12 (in fact equal).

    On every branch of the coefficients (series below SMALL, closed form above, the near-π log),
    with leading batch dimensions and a single vector.
    """
    phi = theta * axes(gen, 24).reshape(4, 6, 3)
    ref = reference_maps(phi)
    new = {
        "exp": so3.exp(phi),
        "right": so3.right_jacobian(phi),
        "right_inverse": so3.right_jacobian_inverse(phi),
        "left": so3.left_jacobian(phi),
        "left_inverse": so3.left_jacobian_inverse(phi),
    }
    for name, value in new.items():
        torch.testing.assert_close(value, ref[name], rtol=0, atol=1e-12, msg=name)
    both = so3.exp_and_right_jacobian(phi)
    torch.testing.assert_close(both[0], ref["exp"], rtol=0, atol=1e-12)
    torch.testing.assert_close(both[1], ref["right"], rtol=0, atol=1e-12)
    torch.testing.assert_close(so3.hat(phi), reference_hat(phi), rtol=0, atol=0)  # ±1 products
    m = ref["exp"] + 0.1 * phi[..., None]  # not a rotation: vee of a general matrix
    earlier_vee = 0.5 * torch.stack(
        (m[..., 2, 1] - m[..., 1, 2], m[..., 0, 2] - m[..., 2, 0], m[..., 1, 0] - m[..., 0, 1]), -1
    )
    torch.testing.assert_close(so3.vee(m), earlier_vee, rtol=0, atol=0)  # ±½ products, exact
    other = axes(gen, 24).reshape(4, 6, 3)
    earlier_angle = so3.angle(ref["exp"].mT @ reference_maps(other)["exp"])
    torch.testing.assert_close(so3.angle_between(phi, other), earlier_angle, rtol=0, atol=1e-12)
    one = phi[0, 0]
    torch.testing.assert_close(so3.exp(one), ref["exp"][0, 0], rtol=0, atol=1e-12)
    assert so3.hat(one).shape == (3, 3)


def test_hat_keeps_dtype_device_and_gradients(gen):
    v = torch.randn(5, 3, generator=gen, dtype=F64).requires_grad_(True)
    (so3.hat(v) * torch.arange(9, dtype=F64).reshape(3, 3)).sum().backward()
    # d/dv of Σ c_ij [v]×_ij: x from (2,1) - (1,2), y from (0,2) - (2,0), z from (1,0) - (0,1)
    expected = torch.tensor([7.0 - 5.0, 2.0 - 6.0, 3.0 - 1.0], dtype=F64).expand(5, 3)
    torch.testing.assert_close(v.grad, expected, rtol=0, atol=0)
    assert so3.hat(v.detach().float()).dtype == torch.float32
    with torch.inference_mode():  # the kept constant is made outside inference mode
        assert so3.hat(torch.ones(3, dtype=torch.float16)).dtype == torch.float16


def test_a_batch_with_every_branch_gives_the_earlier_numbers(gen):
    """Small, regular and near-π angles in one batch (each coefficient takes both branches)."""
    theta = torch.tensor([0.0, 1e-9, 0.99e-4, 1.01e-4, 0.5, 2.5, math.pi], dtype=F64)
    phi = theta[:, None] * axes(gen, 7)
    ref = reference_maps(phi)
    torch.testing.assert_close(so3.exp(phi), ref["exp"], rtol=0, atol=1e-12)
    torch.testing.assert_close(so3.right_jacobian(phi), ref["right"], rtol=0, atol=1e-12)
    torch.testing.assert_close(
        so3.left_jacobian_inverse(phi), ref["left_inverse"], rtol=0, atol=1e-12
    )
    back = so3.log(so3.exp(phi))
    torch.testing.assert_close(back[:-1], phi[:-1], rtol=0, atol=1e-12)  # rounding (as above)
    assert abs(float(back[-1].norm()) - math.pi) < 1e-12  # ±πk at π
