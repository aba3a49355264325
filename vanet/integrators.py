"""Adaptive integrators of the generation flow in the time variable s, chosen by name.

The motion (4)-(6) is an ODE dy/ds = f(y) in y = (u, Λ). An integrator proposes a step of its own
size per batch element and evaluates the flow at the proposed state; the generator accepts the step
only if V (9) does not increase there (for ``euler``: decreases by at least half of what its
slope predicts), so V is non-increasing at every accepted step whatever the integrator. The local
error is estimated on the leading ``problem.control`` components of y (the input units u, i.e. the
generated joint path) against ``atol + rtol |u|``; the multipliers Λ are left to the V test.

- ``euler``: explicit Euler, no error estimate: the step grows by 1.5 after an accepted step and
  halves after a rejected one (a line search on V).
- ``heun``: Heun's method with the embedded Euler solution, order 2(1).
- ``rkf45``: Runge-Kutta-Fehlberg, order 5(4), advanced with the fifth-order solution.
- ``implicit-euler``: linearly implicit Euler (a Rosenbrock-W method of order 1) on u with the
  Gauss-Newton stiffness ∂u̇/∂u ≈ -η A ḡ'(Σ λ^k J^kᵀ W^k J^k + I) ḡ', Λ explicit, with Shampine's
  filtered error estimate. Stable for the stiff problems that large weight ratios make (a point
  weighted 1/distance next to its goal, Fig. 8(b)-(d)).
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any, NamedTuple, Protocol

import torch


class Evaluation(Protocol):
    """What a problem answers at a state: the slope, and the stiffness of its u block."""

    ydot: torch.Tensor  # (B, D)
    stiff: torch.Tensor  # (B, c, c), ∂u̇/∂u (approximately), c = problem.control


class Problem(Protocol):
    """The flow with the step's plan fixed."""

    control: int

    def evaluate(self, y: torch.Tensor) -> Any:
        """The :class:`Evaluation` at state ``y`` (B, D)."""
        ...


class Proposal(NamedTuple):
    """A proposed step.

    Attributes:
        y: (B, D) state after the step.
        at: The problem's evaluation at ``y``.
        error: (B,) local error in units of the tolerance (accept when <= 1); 0 without estimate.
    """

    y: torch.Tensor
    at: Any
    error: torch.Tensor


class Integrator:
    """Base class: tolerances, the acceptance margin and the step-size controller.

    Args:
        atol: Absolute error tolerance of the controlled components (u, in rad).
        rtol: Relative error tolerance of the controlled components.

    Class attributes: ``order_low`` (order of the error estimate's lower solution; None without an
    estimate), ``decrease`` (fraction of the slope-predicted decrease of V an accepted step must
    achieve).
    """

    order_low: int | None = None
    decrease: float = 0.0

    def __init__(self, atol: float = 1e-3, rtol: float = 1e-3):
        self.atol = atol
        self.rtol = rtol

    def step(self, problem: Problem, y: torch.Tensor, at: Any, h: torch.Tensor) -> Proposal:
        """One step of size ``h`` (B,) from ``y`` (B, D), where ``at`` is the evaluation at y."""
        raise NotImplementedError

    def _norm(self, diff: torch.Tensor, y: torch.Tensor, y_new: torch.Tensor) -> torch.Tensor:
        """Scaled max-norm (B,) of an error estimate ``diff`` (B, c) of the controlled part."""
        c = diff.shape[-1]
        scale = self.atol + self.rtol * torch.maximum(y[:, :c].abs(), y_new[:, :c].abs())
        return (diff.abs() / scale).amax(dim=-1)

    def resize(self, h: torch.Tensor, error: torch.Tensor, accepted: torch.Tensor) -> torch.Tensor:
        """The next step size (B,) after a step of size ``h`` with ``error``, accepted or not."""
        if self.order_low is None:
            return torch.where(accepted, 1.5 * h, 0.5 * h)
        factor = (0.9 * error.clamp_min(1e-10) ** (-1.0 / (self.order_low + 1))).clamp(0.2, 5.0)
        # A step rejected by V although its error was acceptable: halve it.
        factor = torch.where(~accepted & (error <= 1.0), factor.clamp_max(0.5), factor)
        return h * factor


class ExplicitRK(Integrator):
    """An explicit Runge-Kutta method given by its Butcher tableau.

    Class attributes: ``a`` (stage coefficients, one row per stage after the first), ``b``
    (weights of the propagated solution), ``b_low`` (weights of the embedded solution, or None).
    """

    a: Sequence[Sequence[float]] = ()
    b: Sequence[float] = (1.0,)
    b_low: Sequence[float] | None = None

    def step(self, problem: Problem, y: torch.Tensor, at: Any, h: torch.Tensor) -> Proposal:
        """One explicit step; the error is the difference of the two solutions."""
        hh = h[:, None]
        ks = [at.ydot]
        for row in self.a:
            incr = sum(c * k for c, k in zip(row, ks) if c != 0.0)
            ks.append(problem.evaluate(y + hh * incr).ydot)
        y_new = y + hh * sum(c * k for c, k in zip(self.b, ks) if c != 0.0)
        at_new = problem.evaluate(y_new)
        if self.b_low is None:
            return Proposal(y_new, at_new, torch.zeros_like(h))
        diff = hh * sum((c - cl) * k for c, cl, k in zip(self.b, self.b_low, ks) if c != cl)
        return Proposal(y_new, at_new, self._norm(diff[:, : problem.control], y, y_new))


class Euler(ExplicitRK):
    """Explicit Euler with a sufficient-decrease test on V (Armijo's rule, with c = 1/2)."""

    decrease = 0.5


class Heun(ExplicitRK):
    """Heun's method, order 2, with the embedded Euler solution for the error."""

    a = ((1.0,),)
    b = (0.5, 0.5)
    b_low = (1.0, 0.0)
    order_low = 1


class Fehlberg45(ExplicitRK):
    """Runge-Kutta-Fehlberg 4(5), advanced with the fifth-order solution."""

    a = (
        (1 / 4,),
        (3 / 32, 9 / 32),
        (1932 / 2197, -7200 / 2197, 7296 / 2197),
        (439 / 216, -8.0, 3680 / 513, -845 / 4104),
        (-8 / 27, 2.0, -3544 / 2565, 1859 / 4104, -11 / 40),
    )
    b = (16 / 135, 0.0, 6656 / 12825, 28561 / 56430, -9 / 50, 2 / 55)
    b_low = (25 / 216, 0.0, 1408 / 2565, 2197 / 4104, -1 / 5, 0.0)
    order_low = 4


class ImplicitEuler(Integrator):
    """Linearly implicit Euler on the controlled block, explicit on the rest.

    With S ≈ ∂u̇/∂u the evaluation's ``stiff`` matrix, the step solves (I - h S) Δu = h u̇ and sets
    ΔΛ = h Λ̇. The local error h/2 (u̇(y_new) - u̇(y)) is filtered by (I - h S)^{-1} (Shampine), so
    that stiff components, which the method damps, do not limit the step.
    """

    order_low = 1

    def step(self, problem: Problem, y: torch.Tensor, at: Any, h: torch.Tensor) -> Proposal:
        """One linearly implicit step."""
        c = problem.control
        hh = h[:, None]
        eye = torch.eye(c, dtype=y.dtype, device=y.device)
        lhs = eye - h[:, None, None] * at.stiff  # (B, c, c)
        lu = torch.linalg.lu_factor_ex(lhs)[:2]
        du = torch.linalg.lu_solve(*lu, (hh * at.ydot[:, :c])[..., None])[..., 0]
        y_new = torch.cat((y[:, :c] + du, y[:, c:] + hh * at.ydot[:, c:]), -1)
        at_new = problem.evaluate(y_new)
        local = 0.5 * hh * (at_new.ydot[:, :c] - at.ydot[:, :c])
        diff = torch.linalg.lu_solve(*lu, local[..., None])[..., 0]
        return Proposal(y_new, at_new, self._norm(diff, y, y_new))


#: Integrators by name, as YAML writes them (``solver.integrator``).
INTEGRATORS: dict[str, type[Integrator]] = {
    "euler": Euler,
    "heun": Heun,
    "rkf45": Fehlberg45,
    "implicit-euler": ImplicitEuler,
}
