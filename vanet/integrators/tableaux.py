"""The integrators' coefficients: Butcher tableaux and Rosenbrock methods, by name.

Pure data for :mod:`vanet.integrators`, which holds the methods that use them.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import NamedTuple


class Tableau(NamedTuple):
    """An explicit Runge-Kutta method with an optional embedded error estimate.

    Attributes:
        c: (s,) stage times as fractions of the step (c[0] = 0).
        a: s - 1 rows: the coefficients of stages 2..s on the stages before them.
        b: (s,) weights of the propagated solution.
        e: Error weights b - b̂ of the embedded solution b̂, over the s stages and, with s + 1
            entries, the slope at the new state too (first same as last, FSAL); None without an
            estimate.
        order_low: Order of the embedded solution b̂ (None without an estimate).
    """

    c: tuple[float, ...]
    a: tuple[tuple[float, ...], ...]
    b: tuple[float, ...]
    e: tuple[float, ...] | None = None
    order_low: int | None = None


def _difference(b: Sequence[float], b_low: Sequence[float]) -> tuple[float, ...]:
    return tuple(x - y for x, y in zip(b, b_low))


#: The methods' tableaux, by the names the registries use.
TABLEAUX: dict[str, Tableau] = {
    "euler": Tableau(c=(0.0,), a=(), b=(1.0,)),
    "heun": Tableau(
        c=(0.0, 1.0), a=((1.0,),), b=(0.5, 0.5), e=_difference((0.5, 0.5), (1.0, 0.0)), order_low=1
    ),
    "rkf45": Tableau(
        c=(0.0, 1 / 4, 3 / 8, 12 / 13, 1.0, 1 / 2),
        a=(
            (1 / 4,),
            (3 / 32, 9 / 32),
            (1932 / 2197, -7200 / 2197, 7296 / 2197),
            (439 / 216, -8.0, 3680 / 513, -845 / 4104),
            (-8 / 27, 2.0, -3544 / 2565, 1859 / 4104, -11 / 40),
        ),
        b=(16 / 135, 0.0, 6656 / 12825, 28561 / 56430, -9 / 50, 2 / 55),
        e=_difference(
            (16 / 135, 0.0, 6656 / 12825, 28561 / 56430, -9 / 50, 2 / 55),
            (25 / 216, 0.0, 1408 / 2565, 2197 / 4104, -1 / 5, 0.0),
        ),
        order_low=4,
    ),
    "rk4": Tableau(
        c=(0.0, 1 / 2, 1 / 2, 1.0),
        a=((1 / 2,), (0.0, 1 / 2), (0.0, 0.0, 1.0)),
        b=(1 / 6, 1 / 3, 1 / 3, 1 / 6),
    ),
    "dopri5": Tableau(
        c=(0.0, 1 / 5, 3 / 10, 4 / 5, 8 / 9, 1.0),
        a=(
            (1 / 5,),
            (3 / 40, 9 / 40),
            (44 / 45, -56 / 15, 32 / 9),
            (19372 / 6561, -25360 / 2187, 64448 / 6561, -212 / 729),
            (9017 / 3168, -355 / 33, 46732 / 5247, 49 / 176, -5103 / 18656),
        ),
        b=(35 / 384, 0.0, 500 / 1113, 125 / 192, -2187 / 6784, 11 / 84),
        e=(71 / 57600, 0.0, -71 / 16695, 71 / 1920, -17253 / 339200, 22 / 525, -1 / 40),
        order_low=4,
    ),
    "bosh3": Tableau(
        c=(0.0, 1 / 2, 3 / 4),
        a=((1 / 2,), (0.0, 3 / 4)),
        b=(2 / 9, 1 / 3, 4 / 9),
        e=(-5 / 72, 1 / 12, 1 / 9, -1 / 8),
        order_low=2,
    ),
}


class RosenbrockTableau(NamedTuple):
    """A Rosenbrock method in the form of Hairer & Wanner's codes (stage increments k_i).

    With G = 1/(h γ) − J (J = ∂f/∂y at y), stage i solves G k_i = f(y + Σ_{j<i} a_ij k_j) +
    Σ_{j<i} (c_ij / h) k_j; then y_new = y + Σ m_i k_i and the error estimate is Σ e_i k_i.

    Attributes:
        gamma: γ, the diagonal of the method.
        a: Rows 2..s of a (a stage with an all-zero row is evaluated at y: f(y) is reused).
        c: Rows 2..s of c.
        m: (s,) weights of the solution.
        e: (s,) weights of the error estimate.
        order_low: Order of the embedded solution.
    """

    gamma: float
    a: tuple[tuple[float, ...], ...]
    c: tuple[tuple[float, ...], ...]
    m: tuple[float, ...]
    e: tuple[float, ...]
    order_low: int


_RODAS4_A5 = (1.221224509226641, 6.019134481288629, 12.53708332932087, -0.687886036105895)
#: Rosenbrock methods' coefficients (Hairer & Wanner's RODAS; Sandu et al. 1997's RODAS3).
ROSENBROCK: dict[str, RosenbrockTableau] = {
    "rodas3": RosenbrockTableau(
        gamma=0.5,
        a=((0.0,), (2.0, 0.0), (2.0, 0.0, 1.0)),
        c=((4.0,), (1.0, -1.0), (1.0, -1.0, -8.0 / 3.0)),
        m=(2.0, 0.0, 1.0, 1.0),
        e=(0.0, 0.0, 0.0, 1.0),
        order_low=2,
    ),
    "rodas4": RosenbrockTableau(
        gamma=0.25,
        a=(
            (1.544,),
            (0.9466785280815826, 0.2557011698983284),
            (3.314825187068521, 2.896124015972201, 0.9986419139977817),
            _RODAS4_A5,
            (*_RODAS4_A5, 1.0),
        ),
        c=(
            (-5.6688,),
            (-2.430093356833875, -0.2063599157091915),
            (-0.1073529058151375, -9.594562251023355, -20.47028614809616),
            (7.496443313967647, -10.24680431464352, -33.99990352819905, 11.7089089320616),
            (
                8.083246795921522,
                -7.981132988064893,
                -31.52159432874371,
                16.31930543123136,
                -6.058818238834054,
            ),
        ),
        m=(*_RODAS4_A5, 1.0, 1.0),
        e=(0.0, 0.0, 0.0, 0.0, 0.0, 1.0),
        order_low=3,
    ),
}


__all__ = ["ROSENBROCK", "TABLEAUX", "RosenbrockTableau", "Tableau"]
