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
    ("name", "order"), [("euler", 1), ("heun", 2), ("rkf45", 5), ("implicit-euler", 1)]
)
def test_local_error_has_the_methods_order(name, order):
    # One step of a method of order q errs by C h^(q+1): halving h divides it by 2^(q+1).
    ratio = one_step_error(name, 0.1) / one_step_error(name, 0.05)
    assert math.log2(ratio) == pytest.approx(order + 1, abs=0.15)


@pytest.mark.parametrize("name", ["heun", "rkf45", "implicit-euler"])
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


def test_implicit_euler_is_stable_on_a_stiff_problem_where_explicit_steps_explode():
    problem = Linear(1e6, 3)
    y = torch.ones(1, 3, dtype=torch.float64)
    h = torch.tensor([1.0], dtype=torch.float64)  # a million times the explicit stability limit
    implicit = INTEGRATORS["implicit-euler"]().step(problem, y, problem.evaluate(y), h)
    explicit = INTEGRATORS["euler"]().step(problem, y, problem.evaluate(y), h)
    assert float(implicit.y.abs().max()) < 1e-5  # (1 + h k)^-1 = 1e-6: damped, like the solution
    assert float(explicit.y.abs().max()) > 1e5  # 1 - h k: blown up


def test_step_size_controller_grows_after_small_errors_and_shrinks_after_rejections():
    heun = INTEGRATORS["heun"]()
    h = torch.tensor([0.1, 0.1, 0.1], dtype=torch.float64)
    error = torch.tensor([0.01, 4.0, 0.5], dtype=torch.float64)
    accepted = torch.tensor([True, False, False])  # the last: error fine, rejected by V
    new = heun.resize(h, error, accepted)
    assert float(new[0]) > 0.1 and float(new[1]) < 0.1 and float(new[2]) <= 0.05
