"""The integrators on linear ODEs with known solutions: orders, error estimates, stiff stability."""

from __future__ import annotations

import math
from typing import NamedTuple

import pytest
import torch

from vanet.integrators import INTEGRATORS


class Slope(NamedTuple):
    ydot: torch.Tensor
    stiff: torch.Tensor


class Linear:
    """dy/ds = -k y for every component; the stiffness of the controlled block is -k I."""

    def __init__(self, k: float, control: int):
        self.k, self.control = k, control

    def evaluate(self, y: torch.Tensor) -> Slope:
        eye = torch.eye(self.control, dtype=y.dtype).expand(y.shape[0], -1, -1)
        return Slope(-self.k * y, -self.k * eye)


def one_step_error(name: str, h: float) -> float:
    problem = Linear(1.0, 2)
    y = torch.tensor([[1.0, -0.5, 2.0]], dtype=torch.float64)
    step = INTEGRATORS[name]().step(
        problem, y, problem.evaluate(y), torch.tensor([h], dtype=torch.float64)
    )
    return float((step.y - y * math.exp(-h)).abs().max())


@pytest.mark.parametrize(
    ("name", "order"),
    [("euler", 1), ("heun", 2), ("rkf45", 5), ("implicit-euler", 1), ("ros34pw2", 3)],
)
def test_local_error_has_the_methods_order(name, order):
    # One step of a method of order q errs by C h^(q+1): halving h divides it by 2^(q+1).
    ratio = one_step_error(name, 0.1) / one_step_error(name, 0.05)
    assert math.log2(ratio) == pytest.approx(order + 1, abs=0.15)


@pytest.mark.parametrize("name", ["heun", "rkf45", "implicit-euler", "ros34pw2"])
def test_error_estimate_tracks_the_true_error_of_the_controlled_block(name):
    problem = Linear(1.0, 2)
    y = torch.tensor([[1.0, -0.5, 2.0]], dtype=torch.float64)
    integrator = INTEGRATORS[name](atol=1e-6, rtol=0.0)
    small = integrator.step(
        problem, y, problem.evaluate(y), torch.tensor([0.01], dtype=torch.float64)
    ).error
    large = integrator.step(
        problem, y, problem.evaluate(y), torch.tensor([0.1], dtype=torch.float64)
    ).error
    # The estimate is that of the lower-order solution: order_low + 1 in h.
    assert math.log2(float(large / small)) / math.log2(10) == pytest.approx(
        integrator.order_low + 1, abs=0.2
    )


@pytest.mark.parametrize("name", ["implicit-euler", "ros34pw2"])
def test_linearly_implicit_steps_are_stable_on_a_stiff_problem_where_explicit_steps_explode(name):
    problem = Linear(1e6, 3)
    y = torch.ones(1, 3, dtype=torch.float64)
    h = torch.tensor([1.0], dtype=torch.float64)  # a million times the explicit stability limit
    implicit = INTEGRATORS[name]().step(problem, y, problem.evaluate(y), h)
    explicit = INTEGRATORS["euler"]().step(problem, y, problem.evaluate(y), h)
    # Both are L-stable: R(z) = O(1/z) as z = -h k → -∞ ((1 + h k)^-1 = 1e-6 for implicit Euler,
    # 2.9e-6 for ROS34PW2): damped, like the solution e^-1e6.
    assert float(implicit.y.abs().max()) < 1e-5
    assert float(explicit.y.abs().max()) > 1e5  # 1 - h k: blown up


class Quadratic:
    """dy0/ds = -y0² (y0 = 1/(1 + s) from y0(0) = 1), dy1/ds = y0 (y1 = log(1 + s)), with the
    controlled block's stiffness -2 y0 scaled by ``wrong`` (1: exact)."""

    control = 1

    def __init__(self, wrong: float):
        self.wrong = wrong

    def evaluate(self, y: torch.Tensor) -> Slope:
        ydot = torch.stack((-(y[:, 0] ** 2), y[:, 0]), -1)
        return Slope(ydot, (-2.0 * self.wrong * y[:, 0])[:, None, None])


def global_error(wrong: float, n: int) -> float:
    problem, method = Quadratic(wrong), INTEGRATORS["ros34pw2"]()
    y = torch.tensor([[1.0, 0.0]], dtype=torch.float64)
    h = torch.tensor([1.0 / n], dtype=torch.float64)
    for _ in range(n):
        y = method.step(problem, y, problem.evaluate(y), h).y
    exact = torch.tensor([0.5, math.log(2.0)], dtype=torch.float64)
    return float((y[0] - exact).abs().max())


@pytest.mark.parametrize("wrong", [1.0, 0.0, 0.3, 3.0])
def test_ros34pw2_is_a_w_method_of_order_3_on_a_nonlinear_problem(wrong):
    """Global error at s = 1 with n and 2n steps: order 3 with the exact stiffness and with a
    wrong one (a W-method: the generator's stiffness is only the Gauss-Newton approximation)."""
    ratio = global_error(wrong, 32) / global_error(wrong, 64)
    # Measured orders 2.93-3.01 at these step sizes; 0.2 leaves room for the pre-asymptotic regime.
    assert math.log2(ratio) == pytest.approx(3.0, abs=0.2)


def test_step_size_controller_grows_after_small_errors_and_shrinks_after_rejections():
    heun = INTEGRATORS["heun"]()
    h = torch.tensor([0.1, 0.1, 0.1], dtype=torch.float64)
    error = torch.tensor([0.01, 4.0, 0.5], dtype=torch.float64)
    accepted = torch.tensor([True, False, False])  # the last: error fine, rejected by V
    new = heun.resize(h, error, accepted)
    assert float(new[0]) > 0.1 and float(new[1]) < 0.1 and float(new[2]) <= 0.05
