"""Integrators of ordinary differential equations in time (:data:`ODE_INTEGRATORS`), for the closed loop of Sec. IV (see :mod:`vanet.integrators`)."""

from __future__ import annotations

from collections.abc import Callable
from typing import Any, NamedTuple

import torch

from vanet.errors import ArgumentError, VanetError
from vanet.integrators.stepsize import StepSize, _tolerance, _weighted
from vanet.integrators.tableaux import ROSENBROCK, TABLEAUX, RosenbrockTableau, Tableau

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
        state_axis: int = -1,
    ) -> Attempt:
        """Try one step per row: row b from (t_b, y_b) over h_b, on its own (nothing is accepted).

        Args:
            f: The right-hand side, called on (B, d) states (and (B,) times).
            t: (B,) times [s].
            y: (B, d) states.
            h: (B,) steps [s].
            slope: (B, d) f(t, y).
            jacobian: Unused by explicit methods.
            state_axis: The axis of ``y``, ``slope`` and f's states that holds a state: -1 as
                above, 0 for states as columns (d, B) (the compiled kernels' layout).
        """
        tab = self.tableau
        hh = h[:, None] if state_axis == -1 else h
        k = [slope]
        for c, row in zip(tab.c[1:], tab.a):
            k.append(f(t + c * h, y + _weighted(hh, row, k)))
        y_new = y + _weighted(hh, tab.b, k)
        if tab.e is None:
            return Attempt(y_new, torch.zeros_like(h), None)
        if len(tab.e) > len(k):  # the slope at the new state (FSAL)
            k.append(f(t + h, y_new))
        scale = _tolerance(y, y_new, self.atol, self.rtol)
        error = (_weighted(hh, tab.e, k) / scale).square().mean(state_axis).sqrt()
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
        state_axis: int = -1,
    ) -> Attempt:
        """Try one step per row (as :meth:`ODEIntegrator.attempt`), with J = ∂f/∂y (B, d, d) at y.

        States as rows only (``state_axis`` -1): the compiled kernels solve the stages
        themselves (:func:`vanet.kernels.control_step.rosenbrock_attempt`).
        """
        if jacobian is None:
            raise VanetError(f"{type(self).__name__} needs the Jacobian df/dy")
        if state_axis != -1:
            raise VanetError(f"{type(self).__name__} takes states as rows (state_axis -1)")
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
