"""The one integrator stack: Butcher tableaux, a step-size controller, and integrators chosen by name.

Two kinds of problem use it, with one set of tableaux and one step-size rule:

- **The generation flow** dy/ds = f(y) in y = (u, Λ) (Sec. III, (4)-(6)), :data:`INTEGRATORS`.
  An integrator *proposes* a step of its own size per batch element and evaluates the flow at the
  proposed state; the generator accepts the step only if V (9) does not increase there (for
  ``euler``: decreases by at least half of what its slope predicts), so V is non-increasing at
  every accepted step whatever the integrator. The local error is estimated on the leading
  ``problem.control`` components of y (the input units u, i.e. the generated joint path) against
  ``atol + rtol |u|`` in the max-norm; the multipliers Λ are left to the V test.

  - ``euler``: explicit Euler, no error estimate: the step grows by 1.5 after an accepted step and
    halves after a rejected one (a line search on V).
  - ``heun``: Heun's method with the embedded Euler solution, order 2(1).
  - ``rkf45``: Runge-Kutta-Fehlberg, order 5(4), advanced with the fifth-order solution.
  - ``implicit-euler``: linearly implicit Euler (a Rosenbrock-W method of order 1) on u with the
    Gauss-Newton stiffness ∂u̇/∂u ≈ -η A ḡ'(Σ λ^k J^kᵀ W^k J^k + I) ḡ', Λ explicit, with
    Shampine's filtered error estimate. Stable for the stiff problems that large weight ratios
    make (a point weighted 1/distance next to its goal, Fig. 8(b)-(d)).
  - ``ros34pw2``: the Rosenbrock-W method ROS34PW2, order 3(2), L-stable, on u with the same
    stiffness (a W-method keeps its order with an approximate one); Λ explicit.

- **Ordinary differential equations in time** ẏ = f(t, y) (the closed loop of Sec. IV),
  :data:`ODE_INTEGRATORS`: ``step(f, t, y, dt) -> Step`` accepts its own step, retrying smaller
  until the embedded error's RMS, scaled by ``atol + rtol |y|``, is at most 1; ``attempt(f, t, y,
  h, slope) -> Attempt`` tries one step per row of a batch, each row with its own t and h and its
  own error, so that a caller can accept or reject the rows one by one (``resize`` gives each
  row's next step) and a row of a batch follows exactly the steps it takes alone.

  - ``rk4``: the classical fourth-order Runge-Kutta method with a fixed step.
  - ``dopri5``: Dormand-Prince 5(4), seven stages with FSAL (six evaluations a step).
  - ``bosh3``: Bogacki-Shampine 3(2), four stages with FSAL (three evaluations a step).
  - ``rodas3``, ``rodas4``: stiffly accurate, L-stable Rosenbrock methods of order 3(2) with four
    stages (three evaluations) and 4(3) with six stages (Hairer & Wanner, *Solving ODEs II*,
    1996, Sec. IV.7), linearly implicit with the Jacobian ∂f/∂y the caller supplies
    (:func:`jacobian_by_differences`): their steps are limited by accuracy, not by the stiffness
    of the damping and the stops. For autonomous systems (ẏ = f(y)).

Both kinds size the next step by :class:`StepSize`: h · clamp(0.9 err^(−1/p), 0.2, 5), p the order
of the embedded (lower) solution plus one.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Callable, Sequence
from typing import Any, NamedTuple, Protocol

import torch

from vanet.errors import ArgumentError, VanetError
from vanet.tableaux import ROSENBROCK, TABLEAUX, RosenbrockTableau, Tableau

# ----------------------------------------------------------------------------------------------
# The step-size controller (the tableaux are in :mod:`vanet.tableaux`)


def _weighted(h: Any, weights: Sequence[float], ks: Sequence[torch.Tensor]) -> torch.Tensor:
    """The increment h Σ_i w_i k_i over the non-zero weights (h a number or a (B, 1) tensor)."""
    terms = [w * k for w, k in zip(weights, ks) if w != 0.0]
    total = terms[0] if terms else torch.zeros_like(ks[0])
    for term in terms[1:]:
        total = total + term
    return h * total


def _tolerance(y: torch.Tensor, y_new: torch.Tensor, atol: float, rtol: float) -> torch.Tensor:
    """The error scale atol + rtol max(|y|, |y_new|), elementwise."""
    return atol + rtol * torch.maximum(y.abs(), y_new.abs())


#: The step-size controller's safety factor and its bounds on the change of the step.
SAFETY, SHRINK, GROW = 0.9, 0.2, 5.0


@dataclasses.dataclass(frozen=True)
class StepSize:
    """The step-size controller of every adaptive integrator: h_next = h · factor(err).

    factor = clamp(0.9 err^(−1/p), 0.2, 5), with err the scaled local error (accept when <= 1)
    and p the order of the embedded solution plus one.

    Args:
        order: p.
    """

    order: int

    def factor(self, error: torch.Tensor) -> torch.Tensor:
        """The factor for each of a batch of errors (B,)."""
        return (SAFETY * error.clamp_min(1e-10) ** (-1.0 / self.order)).clamp(SHRINK, GROW)

    def scalar_factor(self, error: float) -> float:
        """The factor for one error (in Python floats)."""
        return min(GROW, max(SHRINK, SAFETY * error ** (-1.0 / self.order))) if error > 0 else GROW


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

# ----------------------------------------------------------------------------------------------
# Ordinary differential equations in time: integrators that accept their own steps

#: The right-hand side of an ODE, ẏ = f(t, y), with y of shape (B, d).
#: A right-hand side f(t, y): t a number, or (B,) times for a batch of rows.
Rhs = Callable[[Any, torch.Tensor], torch.Tensor]


class Attempt(NamedTuple):
    """One try of a step per row (see :meth:`ODEIntegrator.attempt`).

    Attributes:
        y: (B, d) proposed state at ``t + h``.
        error: (B,) RMS of the embedded error estimate scaled by ``atol + rtol |y|`` (accept a
            row when <= 1); zeros without an estimate.
        slope: (B, d) f at the proposed state when the method evaluated it (FSAL), else None.
    """

    y: torch.Tensor
    error: torch.Tensor
    slope: torch.Tensor | None


class Step(NamedTuple):
    """One accepted step of an ODE integrator.

    Attributes:
        y: (B, d) state at ``t + dt``.
        dt: The step taken [s].
        dt_next: The step to try next [s].
    """

    y: torch.Tensor
    dt: float
    dt_next: float


class ODEIntegrator:
    """An explicit one-step ODE integrator given by its :class:`Tableau`: ``step(f, t, y, dt)``.

    Without an error estimate every step is taken as asked. With one, a step is accepted when the
    embedded error estimate, scaled by ``atol + rtol |y|``, has RMS <= 1; otherwise it is retried
    with the step :class:`StepSize` gives, and so is the next step sized. A tableau whose error
    uses the slope at the new state (FSAL) hands that slope on as the next step's first stage.

    Args:
        dt: (Initial) step [s], > 0.
        rtol: Relative tolerance, > 0.
        atol: Absolute tolerance, > 0.
        dt_min: Smallest step allowed before giving up [s].
    """

    tableau: Tableau = TABLEAUX["rk4"]

    def __init__(self, dt: float, rtol: float = 1e-6, atol: float = 1e-8, dt_min: float = 1e-9):
        for name, value in (("dt", dt), ("rtol", rtol), ("atol", atol)):
            if not value > 0:
                reason = f"must be > 0, got {value}"
                raise ArgumentError(f"integrator {name} {reason}", name, reason)
        self.dt = float(dt)
        self.rtol, self.atol, self.dt_min = float(rtol), float(atol), float(dt_min)
        order = self.tableau.order_low
        self.step_size = None if order is None else StepSize(order + 1)
        self._last: tuple[torch.Tensor, torch.Tensor] | None = None  # FSAL: (y, f(t, y))

    def _stages(self, f: Rhs, t: float, y: torch.Tensor, dt: float, first: torch.Tensor):
        """The stages k_i and the new state y + dt Σ b_i k_i."""
        tab = self.tableau
        k = [first]
        for c, row in zip(tab.c[1:], tab.a):
            k.append(f(t + c * dt, y + _weighted(dt, row, k)))
        return k, y + _weighted(dt, tab.b, k)

    def step(self, f: Rhs, t: float, y: torch.Tensor, dt: float) -> Step:
        """One accepted step of at most ``dt`` (retried smaller until the error test passes)."""
        tab = self.tableau
        if tab.e is None or self.step_size is None:
            return Step(self._stages(f, t, y, dt, f(t, y))[1], dt, self.dt)
        first = self._last[1] if self._last is not None and self._last[0] is y else f(t, y)
        while True:
            k, y_new = self._stages(f, t, y, dt, first)
            if len(tab.e) > len(k):  # the slope at the new state (FSAL)
                k.append(f(t + dt, y_new))
            err = _weighted(dt, tab.e, k)
            norm = float((err / _tolerance(y, y_new, self.atol, self.rtol)).square().mean().sqrt())
            if norm != norm:  # NaN: the state left the representable range
                raise VanetError(f"integrator: non-finite state at t = {t:.6g} s")
            factor = self.step_size.scalar_factor(norm)
            if norm <= 1.0:
                if len(k) > len(tab.b):
                    self._last = (y_new, k[-1])  # f(t + dt, y_new): the next step's first stage
                return Step(y_new, dt, dt * factor)
            dt *= factor
            if dt < self.dt_min:
                raise VanetError(f"integrator: step below {self.dt_min:g} s at t = {t:.6g} s")

    #: Whether :meth:`attempt` needs the Jacobian ∂f/∂y at y.
    needs_jacobian = False

    def attempt(
        self,
        f: Rhs,
        t: torch.Tensor,
        y: torch.Tensor,
        h: torch.Tensor,
        slope: torch.Tensor,
        jacobian: torch.Tensor | None = None,
    ) -> Attempt:
        """Try one step per row: row b from (t_b, y_b) over h_b, on its own (nothing is accepted).

        Args:
            f: The right-hand side, called on (B, d) states (and (B,) times).
            t: (B,) times [s].
            y: (B, d) states.
            h: (B,) steps [s].
            slope: (B, d) f(t, y).
            jacobian: Unused by explicit methods.
        """
        tab = self.tableau
        hh = h[:, None]
        k = [slope]
        for c, row in zip(tab.c[1:], tab.a):
            k.append(f(t + c * h, y + _weighted(hh, row, k)))
        y_new = y + _weighted(hh, tab.b, k)
        if tab.e is None:
            return Attempt(y_new, torch.zeros_like(h), None)
        if len(tab.e) > len(k):  # the slope at the new state (FSAL)
            k.append(f(t + h, y_new))
        scale = _tolerance(y, y_new, self.atol, self.rtol)
        error = (_weighted(hh, tab.e, k) / scale).square().mean(-1).sqrt()
        return Attempt(y_new, error, k[-1] if len(k) > len(tab.b) else None)

    def resize(self, h: torch.Tensor, error: torch.Tensor) -> torch.Tensor:
        """The step (B,) to try next after trying ``h`` with ``error`` (accepted or not)."""
        if self.step_size is None:
            return torch.full_like(h, self.dt)
        return h * self.step_size.factor(error)


class RK4(ODEIntegrator):
    """The classical fourth-order Runge-Kutta method with a fixed step (global error O(dt⁴))."""

    tableau = TABLEAUX["rk4"]


class EmbeddedRK(ODEIntegrator):
    """An adaptive embedded Runge-Kutta pair (the tableau has an error estimate)."""


class Dopri5(EmbeddedRK):
    """Dormand-Prince 5(4), seven stages with FSAL (six evaluations a step)."""

    tableau = TABLEAUX["dopri5"]


class Bosh3(EmbeddedRK):
    """Bogacki-Shampine 3(2), four stages with FSAL (three evaluations a step)."""

    tableau = TABLEAUX["bosh3"]


class Rosenbrock(ODEIntegrator):
    """A linearly implicit Rosenbrock method (:class:`RosenbrockTableau`) for ẏ = f(y).

    Only :meth:`attempt` (with the Jacobian) is offered; ``step`` is for the explicit methods.
    """

    rosenbrock: RosenbrockTableau = ROSENBROCK["rodas3"]
    needs_jacobian = True

    def __init__(self, dt: float, rtol: float = 1e-6, atol: float = 1e-8, dt_min: float = 1e-9):
        super().__init__(dt, rtol, atol, dt_min)
        self.step_size = StepSize(self.rosenbrock.order_low + 1)

    def step(self, f: Rhs, t: float, y: torch.Tensor, dt: float) -> Step:
        """Not offered: Rosenbrock methods need the Jacobian, see :meth:`attempt`."""
        raise VanetError(f"{type(self).__name__} steps through attempt(..., jacobian)")

    def attempt(
        self,
        f: Rhs,
        t: torch.Tensor,
        y: torch.Tensor,
        h: torch.Tensor,
        slope: torch.Tensor,
        jacobian: torch.Tensor | None = None,
    ) -> Attempt:
        """Try one step per row (as :meth:`ODEIntegrator.attempt`), with J = ∂f/∂y (B, d, d) at y."""
        if jacobian is None:
            raise VanetError(f"{type(self).__name__} needs the Jacobian df/dy")
        tab = self.rosenbrock
        hh = h[:, None]
        eye = torch.eye(y.shape[-1], dtype=y.dtype, device=y.device)
        lu = torch.linalg.lu_factor(eye / (tab.gamma * hh[..., None]) - jacobian)
        k: list[torch.Tensor] = []
        for i in range(len(tab.m)):
            a = tab.a[i - 1] if i else ()
            stage = f(t, y + _weighted(1.0, a, k)) if any(a) else slope
            if i:
                stage = stage + _weighted(1.0, tab.c[i - 1], k) / hh
            k.append(torch.linalg.lu_solve(*lu, stage[..., None])[..., 0])
        y_new = y + _weighted(1.0, tab.m, k)
        error = _weighted(1.0, tab.e, k)
        error = torch.linalg.lu_solve(*lu, error[..., None])[..., 0] / (tab.gamma * hh)
        scale = _tolerance(y, y_new, self.atol, self.rtol)
        return Attempt(y_new, (error / scale).square().mean(-1).sqrt(), None)


class Rodas3(Rosenbrock):
    """RODAS3: order 3(2), four stages and three evaluations a step, L-stable."""

    rosenbrock = ROSENBROCK["rodas3"]


class Rodas4(Rosenbrock):
    """RODAS4: order 4(3), six stages and six evaluations a step, L-stable."""

    rosenbrock = ROSENBROCK["rodas4"]


def jacobian_by_differences(
    f: Rhs, t: torch.Tensor, y: torch.Tensor, slope: torch.Tensor
) -> torch.Tensor:
    """∂f/∂y by forward differences, all columns of all rows in one call of ``f``.

    Column j of row b is (f(y_b + δ_j e_j) − f(y_b)) / δ_j with δ_j = √ε max(|y_bj|, 1).

    Args:
        f: The right-hand side, called once on the (B·d, d) perturbed states, row-major by
            element (rows b·d .. b·d + d − 1 are element b's).
        t: (B,) times.
        y: (B, d) states.
        slope: (B, d) f(t, y).

    Returns:
        (B, d, d) Jacobians, [b, i, j] = ∂f_i/∂y_j.
    """
    b, d = y.shape
    step = torch.finfo(y.dtype).eps ** 0.5 * y.abs().clamp_min(1.0)  # (B, d)
    moved = y[:, None, :] + torch.diag_embed(step)  # (B, d, d): row j moved along e_j
    rates = f(t.repeat_interleave(d), moved.reshape(b * d, d)).reshape(b, d, d)
    return ((rates - slope[:, None, :]) / step[..., None]).mT


#: ODE integrators by name, for configs (``integrator: {name: dopri5, dt: 0.001}``).
ODE_INTEGRATORS: dict[str, type[ODEIntegrator]] = {
    "rk4": RK4,
    "dopri5": Dopri5,
    "bosh3": Bosh3,
    "rodas3": Rodas3,
    "rodas4": Rodas4,
}
