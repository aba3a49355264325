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
from typing import Any, NamedTuple, Protocol, cast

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


def _rosenbrock_transform(
    alpha: Sequence[Sequence[float]],
    gamma: Sequence[Sequence[float]],
    b: Sequence[float],
    b_low: Sequence[float],
) -> tuple[list[list[float]], list[list[float]], list[float], list[float]]:
    """The coefficients of a Rosenbrock tableau in the variables u_i = Σ_j γ_ij k_j.

    Hairer & Wanner, *Solving ODEs II*, IV.7 (7.25): a = α Γ⁻¹, c = diag(1/γ_ii) - Γ⁻¹, m = b Γ⁻¹
    and the embedded m̂ = b̂ Γ⁻¹, with Γ = (γ_ij) lower triangular (the diagonal included).
    """
    s = len(b)
    inv = [[0.0] * s for _ in range(s)]  # Γ⁻¹ by forward substitution, row by row
    for i in range(s):
        inv[i][i] = 1.0 / gamma[i][i]
        for j in range(i):
            inv[i][j] = -sum(gamma[i][k] * inv[k][j] for k in range(j, i)) / gamma[i][i]
    a = [[sum(alpha[i][k] * inv[k][j] for k in range(j, i)) for j in range(i)] for i in range(s)]
    c = [[-inv[i][j] for j in range(i)] for i in range(s)]
    m = [sum(b[k] * inv[k][j] for k in range(j, s)) for j in range(s)]
    m_low = [sum(b_low[k] * inv[k][j] for k in range(j, s)) for j in range(s)]
    return a, c, m, m_low


class RosenbrockW(Integrator):
    r"""A linearly implicit Rosenbrock-W method on the controlled block, explicit on the rest.

    With S ≈ ∂u̇/∂u the evaluation's ``stiff`` matrix on the controlled block (and 0 on the rest,
    Λ), each stage solves one linear system with the same matrix (Hairer & Wanner IV.7):

    .. math::
        (I - γ h S) k_i = h f(y + Σ_{j<i} α_{ij} k_j) + h S Σ_{j<i} γ_{ij} k_j, \qquad
        y_1 = y + Σ_i b_i k_i,

    with the embedded solution ŷ_1 = y + Σ_i b̂_i k_i for the error (filtered by (I - γ h S)^{-1}).
    A W-method keeps its order
    for any S, which matters here: ``stiff`` is the Gauss-Newton approximation of ∂u̇/∂u. The
    stages are computed in the variables u_i = Σ_j γ_ij k_j, which need no product with S.

    Class attributes: ``alpha`` (α_ij, one row per stage, strictly lower), ``gamma`` (γ_ij, lower
    triangular with the diagonal γ), ``b``, ``b_low`` (b̂).
    """

    alpha: Sequence[Sequence[float]] = ()
    gamma: Sequence[Sequence[float]] = ()
    b: Sequence[float] = ()
    b_low: Sequence[float] = ()

    def __init__(self, atol: float = 1e-3, rtol: float = 1e-3):
        super().__init__(atol, rtol)
        self._a, self._c, self._m, self._m_low = _rosenbrock_transform(
            self.alpha, self.gamma, self.b, self.b_low
        )

    def step(self, problem: Problem, y: torch.Tensor, at: Any, h: torch.Tensor) -> Proposal:
        """One step: one LU factorisation, one solve and one evaluation per stage."""
        c = problem.control
        g = self.gamma[0][0]
        hg = (g * h)[:, None]
        eye = torch.eye(c, dtype=y.dtype, device=y.device)
        lu = torch.linalg.lu_factor_ex(eye - hg[..., None] * at.stiff)[:2]
        us: list[torch.Tensor] = []
        for i, (a_row, c_row) in enumerate(zip(self._a, self._c)):
            slope = at.ydot
            if i:
                arg = y + sum(a * u for a, u in zip(a_row, us) if a != 0.0)
                slope = problem.evaluate(arg).ydot
            rhs = hg * slope + g * sum(cc * u for cc, u in zip(c_row, us) if cc != 0.0)
            du = torch.linalg.lu_solve(*lu, rhs[:, :c, None])[..., 0]
            us.append(torch.cat((du, rhs[:, c:]), -1))
        y_new = y + sum(m * u for m, u in zip(self._m, us) if m != 0.0)
        diff = cast(
            torch.Tensor, sum((m - ml) * u for m, ml, u in zip(self._m, self._m_low, us) if m != ml)
        )
        # The embedded solution is not L-stable (R̂(∞) = -0.48 for ROS34PW2): filter the estimate
        # by (I - γ h S)^{-1} (Shampine, as ImplicitEuler does) so that stiff components, which the
        # method damps, do not limit the step.
        diff = torch.linalg.lu_solve(*lu, diff[:, :c, None])[..., 0]
        return Proposal(y_new, problem.evaluate(y_new), self._norm(diff, y, y_new))


class Ros34PW2(RosenbrockW):
    """ROS34PW2 (Rang & Angermann, BIT 45, 2005): 4 stages, order 3 with an embedded order 2.

    A W-method (order 3 for any S), L-stable and stiffly accurate (y_1 is the last stage's
    argument plus its increment, so that the stiff components are damped to 0 as h S → -∞, like
    the implicit Euler step).
    """

    order_low = 2
    alpha = (
        (),
        (0.87173304301691801,),
        (0.84457060015369423, -0.11299064236484185),
        (0.0, 0.0, 1.0),
    )
    gamma = (
        (0.435866521508459,),
        (-0.87173304301691801, 0.435866521508459),
        (-0.90338057013044082, 0.054180672388095326, 0.435866521508459),
        (0.24212380706095346, -1.2232505839045147, 0.54526025533510214, 0.435866521508459),
    )
    b = (0.24212380706095346, -1.2232505839045147, 1.5452602553351020, 0.435866521508459)
    b_low = (0.37810903145819369, -0.096042292212423178, 0.5, 0.2179332607542295)


INTEGRATORS["ros34pw2"] = Ros34PW2
