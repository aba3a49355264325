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

from vanet.integrators.flow_integrators import (
    INTEGRATORS,
    Euler,
    Evaluation,
    ExplicitRK,
    Fehlberg45,
    Heun,
    ImplicitEuler,
    Integrator,
    Problem,
    Proposal,
    Ros34PW2,
    RosenbrockW,
)
from vanet.integrators.ode_integrators import (
    ODE_INTEGRATORS,
    RK4,
    Attempt,
    Bosh3,
    Dopri5,
    EmbeddedRK,
    ODEIntegrator,
    Rhs,
    Rodas3,
    Rodas4,
    Rosenbrock,
    Step,
    jacobian_by_differences,
)
from vanet.integrators.stepsize import GROW, SAFETY, SHRINK, StepSize
from vanet.integrators.tableaux import TABLEAUX, Tableau

__all__ = [
    "Attempt",
    "Bosh3",
    "Dopri5",
    "EmbeddedRK",
    "Euler",
    "Evaluation",
    "ExplicitRK",
    "Fehlberg45",
    "GROW",
    "Heun",
    "INTEGRATORS",
    "ImplicitEuler",
    "Integrator",
    "ODEIntegrator",
    "ODE_INTEGRATORS",
    "Problem",
    "Proposal",
    "RK4",
    "Rhs",
    "Rodas3",
    "Rodas4",
    "Ros34PW2",
    "Rosenbrock",
    "RosenbrockW",
    "SAFETY",
    "SHRINK",
    "Step",
    "StepSize",
    "TABLEAUX",
    "Tableau",
    "jacobian_by_differences",
]
