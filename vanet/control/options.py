"""The options of a closed-loop simulation (:func:`vanet.control.simulate`): one frozen record."""

from __future__ import annotations

import dataclasses
import math

from vanet.errors import ArgumentError

#: How a simulation computes its steps (:attr:`ControlOptions.backend`).
BACKENDS = ("eager", "compiled", "auto")


@dataclasses.dataclass(frozen=True)
class ControlOptions:
    """How long a simulation runs, when it ends, how it is sampled and how its steps are computed.

    Attributes:
        t_final: Final time [s] (the time cap of every run).
        record_dt: Sampling interval of the result [s]: a sample is taken at the end of the first
            step at or past each multiple of it (steps are not cut to land on samples, only on
            ``t_final``), and rest is checked at every sample.
        rest_velocity: A run is at rest when max |θ̇_j| < this [rad/s] ...
        rest_delta: ... and |δ| < this [N m].
        goal_tolerance: At rest, a run is ``at_goal`` when the last subsystem's point is within
            this distance of its target [task units, m], else ``at_rest_elsewhere``.
        backend: ``eager`` (the reference loop of torch operations), ``compiled`` (a compiled
            kernel of the whole step, :mod:`vanet.kernels.control_step`, compiled first if the
            cache has none) or ``auto``: the kernel when the cache holds one for this closed loop,
            else eager, switching to a kernel compiled on the way only when the run's remaining
            eager time is well above the compile's (``docs/kernels.md``).
        progress: Show a tqdm bar of simulated time on stderr.
    """

    t_final: float = 30.0
    record_dt: float = 0.01
    rest_velocity: float = 1e-4
    rest_delta: float = 1e-4
    goal_tolerance: float = 1e-3
    backend: str = "auto"
    progress: bool = False

    def __post_init__(self) -> None:
        for name in ("t_final", "record_dt", "rest_velocity", "rest_delta", "goal_tolerance"):
            value = getattr(self, name)
            if not (isinstance(value, int | float) and math.isfinite(value) and value > 0):
                reason = f"must be a finite number > 0, got {value!r}"
                raise ArgumentError(f"control option {name} {reason}", name, reason)
        if self.backend not in BACKENDS:
            reason = f"must be one of {', '.join(BACKENDS)}, got {self.backend!r}"
            raise ArgumentError(f"control option backend {reason}", "backend", reason)

    @property
    def tests(self) -> tuple[float, float, float]:
        """(rest_velocity, rest_delta, goal_tolerance): the rest test at every sample."""
        return self.rest_velocity, self.rest_delta, self.goal_tolerance


__all__ = ["BACKENDS", "ControlOptions"]
