"""How the generation flow is integrated and when it stops: the options and the statuses."""

from __future__ import annotations

import dataclasses
import enum
from typing import Literal

from vanet.errors import ParameterError
from vanet.integrators import INTEGRATORS


@dataclasses.dataclass(frozen=True)
class SolverConfig:
    """How the flow is integrated and when it stops.

    Two tolerances of different kinds: the *path tolerance* (``atol``, ``rtol``: how closely the
    discrete steps follow the flow (4)-(6), i.e. the generated joint path) and the *goal
    tolerance* (``tol``: when a point counts as at its target). Loosening the first changes the
    path between θ(0) and the end, not the test at the end.

    Attributes:
        eta: η > 0, the time constant of (4) and (6).
        lambda0: λ^i(0) > 0 (6): one value for every subsystem or one per subsystem.
        gain: ``quadratic`` (dV/ds = -η/2 |Δ^TΛ|², the default) or ``linear`` (dV/ds =
            -η/2 |Δ^TΛ|, the rate (11) as printed); see :mod:`vanet.generation`.
        integrator: A name of :data:`vanet.integrators.INTEGRATORS`.
        atol: Path tolerance: absolute local-error tolerance of u [rad] (Λ is left to the V test).
        rtol: Path tolerance: relative local-error tolerance of u.
        tol: Goal tolerance: a point is at its target when within ``tol`` [m] of it in its
            weighted coordinates; ``converged`` needs every required point
            (:attr:`Planner.required`; every point if none is required) there.
        stop: When a motion ends (:mod:`vanet.generation.stop_rule`): ``rest`` (the default: at the
            flow's equilibrium, the paper's end: every subsystem at its target, or V's stationary
            point in finite s (A → ∞), or δ ≈ 0, or the ``max_steps`` cap) or ``goal`` (vanet's
            early stop: as soon as every required point is within ``tol``).
        stationary_tol: At rest with δ ≈ 0 when |δ| <= ``stationary_tol`` Σ_k E^k [1/rad]: no
            joint motion lowers E to first order (a least-squares point, A → 0).
        trap_gain: At rest with A → ∞ when the scale-free gain Â = A (r̄/2)² (|Δ^TΛ| + |θ(0) -
            θ|)² / (numerator of A) exceeds this (r̄ is the largest joint range): the flow cannot
            lower V any more (the paper's detection of a system trap through A).
        max_steps: Accepted steps per batch element before stopping with ``max_steps``.
        first_step: The first step moves the fastest input unit by this much [rad].
        min_step: A step η h below ``min_step`` (1 + η s) also means the flow is at rest.
        mode: ``path`` (the default: the flow's trajectory within the path tolerance) or
            ``equilibrium`` (only the end matters: the path tolerance is not applied, every step
            is as large as V (9) allows, up to the Newton limit of the ``implicit-euler`` step, a
            Gauss-Newton step on V; the same verdicts end the motion:
            :mod:`vanet.generation.equilibrium`).
        record: ``full`` (every accepted step's state) or ``final`` (the initial and the final
            state of each element only).
        backend: How the loop's iterations are computed: ``eager`` (the reference: the
            library's torch calls, op by op), ``compiled`` (a compiled kernel of the whole
            iteration, :mod:`vanet.kernels.flow_kernel`, loaded from the per-user cache or
            compiled first: tens of seconds of CPU, once per structure and dtype) or ``auto``
            (the default: the kernel when the cache holds one for this structure and dtype, or
            when the batch is large enough that compiling pays; else eager). Runs the kernels do
            not cover (obstacles, failing joints, the multilayer network, several holders, the
            distributed exchange) are eager under ``auto`` and refused under ``compiled``
            (:mod:`vanet.generation.kernel_spec`).
        compile: Replaced by ``backend``; refused with a hint.
        composition: How the subsystems' pulls make the motion: ``sum`` (the paper's weighted sum
            (4), the default) or ``priority`` (beyond the paper: the required subsystems first,
            the preferences in what they leave free, the posture term last, so that a held
            point reaches its constrained optimum: :mod:`vanet.generation.priority`; implicit
            integrators only).
        required_direction: With ``composition: priority``, the direction of the required
            level's pull: ``gradient`` (the subsystems' δ, as in the paper; the default) or
            ``least-squares`` (ours: its damped least-squares direction, which moves the
            required points straight toward their targets; for runs among obstacles,
            ``docs/redundancy.md``).
    """

    eta: float = 1.0
    lambda0: float | tuple[float, ...] = 10.0
    gain: Literal["quadratic", "linear"] = "quadratic"
    integrator: str = "implicit-euler"
    atol: float = 1e-3
    rtol: float = 1e-3
    tol: float = 1e-4
    stop: Literal["rest", "goal"] = "rest"
    stationary_tol: float = 1e-6
    trap_gain: float = 1e12
    max_steps: int = 2000
    first_step: float = 0.05
    min_step: float = 1e-12
    mode: Literal["path", "equilibrium"] = "path"
    record: Literal["full", "final"] = "full"
    backend: Literal["eager", "compiled", "auto"] = "auto"
    compile: bool | None = None
    composition: Literal["sum", "priority"] = "sum"
    required_direction: Literal["gradient", "least-squares"] = "gradient"

    def check(self) -> None:
        """Positive constants, a known integrator, mode, record and stop rule."""
        for name in ("eta", "atol", "rtol", "tol", "stationary_tol", "trap_gain", "first_step"):
            if not getattr(self, name) > 0:
                raise ParameterError(f"{name}: must be > 0, got {getattr(self, name)}")
        lam = self.lambda0 if isinstance(self.lambda0, tuple) else (self.lambda0,)
        if not lam or any(not v > 0 for v in lam):
            raise ParameterError(f"lambda0: every λ^i(0) must be > 0, got {self.lambda0!r}")
        if self.integrator not in INTEGRATORS:
            names = ", ".join(INTEGRATORS)
            raise ParameterError(f"integrator: must be one of {names}, got {self.integrator!r}")
        if self.max_steps < 1:
            raise ParameterError(f"max_steps: must be >= 1, got {self.max_steps}")
        if not 0 < self.min_step < 1:
            raise ParameterError(f"min_step: must be in (0, 1), got {self.min_step}")
        if self.mode == "equilibrium" and self.integrator != "implicit-euler":
            raise ParameterError(
                "mode: equilibrium takes the Newton limit of the implicit-euler step, got "
                f"integrator {self.integrator!r}"
            )
        if self.compile is not None:
            raise ValueError(
                "compile: replaced by solver.backend (eager | compiled | auto): write backend: "
                f"{'compiled' if self.compile else 'eager'}"
            )
        if self.composition == "priority" and self.integrator not in ("implicit-euler", "ros34pw2"):
            raise ValueError(
                "composition: priority steps with the Gauss-Newton stiffness of the composed "
                f"field (implicit-euler or ros34pw2), got integrator {self.integrator!r}"
            )
        if self.required_direction != "gradient" and self.composition != "priority":
            raise ParameterError(
                f"required_direction: {self.required_direction} orders the priority composition's "
                f"levels (composition: priority), got composition {self.composition!r}"
            )
        for name, allowed in (
            ("mode", ("path", "equilibrium")),
            ("record", ("full", "final")),
            ("stop", ("rest", "goal")),
            ("backend", ("eager", "compiled", "auto")),
            ("composition", ("sum", "priority")),
            ("required_direction", ("gradient", "least-squares")),
        ):
            if getattr(self, name) not in allowed:
                raise ParameterError(
                    f"{name}: must be one of {', '.join(allowed)}, got {getattr(self, name)!r}"
                )


class Status(str, enum.Enum):
    """How a batch element's motion ended."""

    CONVERGED = "converged"
    STATIONARY = "stationary"
    LOCAL_MINIMUM = "local_minimum"
    MAX_STEPS = "max_steps"
    RUNNING = "running"

    def describe(self) -> str:
        """One line in words."""
        return _WORDS[self]


_WORDS = {
    Status.CONVERGED: (
        "every required point at its target when the motion ended: at the flow's rest (stop: "
        "rest), or at its first arrival there (stop: goal, the early stop)"
    ),
    Status.STATIONARY: (
        "at rest short of the targets: the subsystems' pulls and the posture term balance "
        "(least-squares point of an over-constrained, singular or out-of-reach set)"
    ),
    Status.LOCAL_MINIMUM: "system trap (A → ∞): joint limits hold the arm short of the targets",
    Status.MAX_STEPS: "step limit reached before the flow came to rest",
    Status.RUNNING: "running",
}

#: The statuses in code order: a status is stored as its index here.
CODES = tuple(Status)
#: The code of :attr:`Status.RUNNING`.
RUNNING = CODES.index(Status.RUNNING)
