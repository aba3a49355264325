"""The generation flow's integrators (:data:`INTEGRATORS`): they propose steps that the generator accepts when V does not increase (see :mod:`vanet.integrators`)."""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any, NamedTuple, Protocol

import torch

from vanet.integrators.stepsize import StepSize, _tolerance, _weighted
from vanet.integrators.tableaux import TABLEAUX, Tableau

# ----------------------------------------------------------------------------------------------
# The generation flow: integrators that propose steps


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
    """Base class of the flow's integrators: tolerances, the acceptance margin and the step size.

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
        scale = _tolerance(y[:, :c], y_new[:, :c], self.atol, self.rtol)
        return (diff.abs() / scale).amax(dim=-1)

    def resize(self, h: torch.Tensor, error: torch.Tensor, accepted: torch.Tensor) -> torch.Tensor:
        """The next step size (B,) after a step of size ``h`` with ``error``, accepted or not."""
        if self.order_low is None:
            return torch.where(accepted, 1.5 * h, 0.5 * h)
        factor = StepSize(self.order_low + 1).factor(error)
        # A step rejected by V although its error was acceptable: halve it.
        factor = torch.where(~accepted & (error <= 1.0), factor.clamp_max(0.5), factor)
        return h * factor


class ExplicitRK(Integrator):
    """An explicit Runge-Kutta method of the flow, given by its :class:`Tableau`."""

    tableau: Tableau = TABLEAUX["euler"]

    def __init_subclass__(cls, **kwargs: Any) -> None:
        super().__init_subclass__(**kwargs)
        cls.order_low = cls.tableau.order_low

    def step(self, problem: Problem, y: torch.Tensor, at: Any, h: torch.Tensor) -> Proposal:
        """One explicit step; the error is the difference of the two solutions."""
        tab = self.tableau
        hh = h[:, None]
        ks = [at.ydot]
        for row in tab.a:
            ks.append(problem.evaluate(y + _weighted(hh, row, ks)).ydot)
        y_new = y + _weighted(hh, tab.b, ks)
        at_new = problem.evaluate(y_new)
        if tab.e is None:
            return Proposal(y_new, at_new, torch.zeros_like(h))
        diff = _weighted(hh, tab.e, [*ks, at_new.ydot])
        return Proposal(y_new, at_new, self._norm(diff[:, : problem.control], y, y_new))


class Euler(ExplicitRK):
    """Explicit Euler with a sufficient-decrease test on V (Armijo's rule, with c = 1/2)."""

    tableau = TABLEAUX["euler"]
    decrease = 0.5


class Heun(ExplicitRK):
    """Heun's method, order 2, with the embedded Euler solution for the error."""

    tableau = TABLEAUX["heun"]


class Fehlberg45(ExplicitRK):
    """Runge-Kutta-Fehlberg 4(5), advanced with the fifth-order solution."""

    tableau = TABLEAUX["rkf45"]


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


class RosenbrockW(Integrator):
    r"""A linearly implicit Rosenbrock-W method on the controlled block, explicit on the rest.

    With S ≈ ∂u̇/∂u the evaluation's ``stiff`` matrix (0 on Λ), every stage solves a system with
    the one matrix I - γ h S (Hairer & Wanner, *Solving ODEs II*, IV.7):
    (I - γ h S) k_i = h f(y + Σ_{j<i} α_ij k_j) + h S Σ_{j<i} γ_ij k_j, y_1 = y + Σ_i b_i k_i,
    and the embedded ŷ_1 = y + Σ_i b̂_i k_i gives the error, filtered by (I - γ h S)^{-1}. A
    W-method keeps its order for any S, which matters here: ``stiff`` is the Gauss-Newton
    approximation. The stages are computed in u_i = Σ_j γ_ij k_j, which need no product with S
    (IV.7 (7.25): a = α Γ⁻¹, c = diag(1/γ) - Γ⁻¹, m = b Γ⁻¹, m̂ = b̂ Γ⁻¹).

    Class attributes: ``alpha`` (s, s) strictly lower, ``gamma`` (s, s) lower triangular with the
    diagonal γ, ``b`` and ``b_low`` (b̂), (s,).
    """

    alpha: Sequence[Sequence[float]] = ()
    gamma: Sequence[Sequence[float]] = ()
    b: Sequence[float] = ()
    b_low: Sequence[float] = ()

    def __init__(self, atol: float = 1e-3, rtol: float = 1e-3):
        super().__init__(atol, rtol)
        inv = torch.linalg.inv(torch.tensor(self.gamma, dtype=torch.float64))
        self._a = (torch.tensor(self.alpha, dtype=torch.float64) @ inv).tolist()
        self._c = (torch.diag(inv.diagonal()) - inv).tolist()
        self._m = (torch.tensor(self.b, dtype=torch.float64) @ inv).tolist()
        self._m_low = (torch.tensor(self.b_low, dtype=torch.float64) @ inv).tolist()

    def step(self, problem: Problem, y: torch.Tensor, at: Any, h: torch.Tensor) -> Proposal:
        """One step: one LU factorisation, one solve and one evaluation per stage."""
        c, g = problem.control, self.gamma[0][0]
        hg = (g * h)[:, None]
        eye = torch.eye(c, dtype=y.dtype, device=y.device)
        lu = torch.linalg.lu_factor_ex(eye - hg[..., None] * at.stiff)[:2]
        us: list[torch.Tensor] = []
        for i in range(len(self.b)):
            slope = at.ydot
            if i:
                slope = problem.evaluate(y + sum(a * u for a, u in zip(self._a[i], us))).ydot
            rhs = hg * slope + g * sum(cc * u for cc, u in zip(self._c[i][:i], us) if cc != 0.0)
            du = torch.linalg.lu_solve(*lu, rhs[:, :c, None])[..., 0]
            us.append(torch.cat((du, rhs[:, c:]), -1))
        y_new = y + sum(m * u for m, u in zip(self._m, us) if m != 0.0)
        diff = sum((m - ml) * u[:, :c] for m, ml, u in zip(self._m, self._m_low, us) if m != ml)
        # The embedded solution is not L-stable (R̂(∞) = -0.48 for ROS34PW2): filter the estimate
        # (Shampine, as ImplicitEuler does) so that the stiff components the method damps do not
        # limit the step.
        diff = torch.linalg.lu_solve(*lu, torch.as_tensor(diff)[..., None])[..., 0]
        return Proposal(y_new, problem.evaluate(y_new), self._norm(diff, y, y_new))


class Ros34PW2(RosenbrockW):
    """ROS34PW2 (Rang & Angermann, BIT 45, 2005): 4 stages, order 3 with an embedded order 2.

    A W-method (order 3 for any S), L-stable and stiffly accurate: stiff components are damped to
    0 as h S → -∞, as by the implicit Euler step.
    """

    order_low = 2
    alpha = (
        (0.0, 0.0, 0.0, 0.0),
        (0.87173304301691801, 0.0, 0.0, 0.0),
        (0.84457060015369423, -0.11299064236484185, 0.0, 0.0),
        (0.0, 0.0, 1.0, 0.0),
    )
    gamma = (
        (0.435866521508459, 0.0, 0.0, 0.0),
        (-0.87173304301691801, 0.435866521508459, 0.0, 0.0),
        (-0.90338057013044082, 0.054180672388095326, 0.435866521508459, 0.0),
        (0.24212380706095346, -1.2232505839045147, 0.54526025533510214, 0.435866521508459),
    )
    b = (0.24212380706095346, -1.2232505839045147, 1.5452602553351020, 0.435866521508459)
    b_low = (0.37810903145819369, -0.096042292212423178, 0.5, 0.2179332607542295)


#: The flow's integrators by name, as YAML writes them (``solver.integrator``).
INTEGRATORS: dict[str, type[Integrator]] = {
    "euler": Euler,
    "heun": Heun,
    "rkf45": Fehlberg45,
    "implicit-euler": ImplicitEuler,
    "ros34pw2": Ros34PW2,
}
