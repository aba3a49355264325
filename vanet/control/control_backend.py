"""Which backend computes a simulation's steps: the eager loop or a compiled kernel (``backend``).

- ``eager``: the reference loop of :mod:`vanet.control.simulation` (torch operations).
- ``compiled``: the kernel of the whole step (:mod:`vanet.kernels.control_step`), loaded from the
  per-user cache (:mod:`vanet.kernels.cache`) or compiled first (tens of seconds of CPU, once per
  structure). Refused in one line for a closed loop no kernel covers
  (:func:`vanet.kernels.control_structure.structure_of` says why). A batch of runs takes the
  kernel of a dynamic batch; a single run on the CPU takes the single-row kernel (a static batch
  of one, temporaries on the stack: ~10× cheaper a step; :func:`vanet.kernels.cache.find`).
- ``auto``: the kernel when the cache holds one that serves the run (for a single run, the
  single-row kernel or else the batch's); else the eager loop, which switches to a kernel
  compiled on the way only when it would repay its compile: once the loop has run
  :data:`PROBE_SECONDS` of CPU, the rest of the run is estimated as if every run went on to
  t_final at the pace so far (an upper bound: a run that comes to rest ends earlier), and the
  kernel is compiled when that estimate exceeds :data:`REPAY` times the compile's expected CPU
  time (the median of the compiles of the same plant and integrator this cache has recorded,
  else :data:`COMPILE_SECONDS`).
"""

from __future__ import annotations

import statistics
import time
from typing import Any

from vanet.control.law import Controller
from vanet.control.options import ControlOptions
from vanet.errors import ArgumentError
from vanet.integrators import ODEIntegrator

#: The CPU time [s] the eager loop runs before ``auto`` estimates the rest of the run.
PROBE_SECONDS = 2.0
#: ``auto`` compiles when the rest of the run's eager estimate exceeds this many compile times.
REPAY = 2.0
#: The expected CPU time of a compile when the cache has recorded none like it [s], by plant:
#: cold compiles measured on the shared 2-core development machine (benchmarks/results/control.md;
#: a chain's step holds three right-hand sides of its CRBA/RNEA and a Rosenbrock solve).
COMPILE_SECONDS = {"planar": 60.0, "chain": 250.0}


class Plan:
    """The backend of one simulation: which one runs, why, and its kernel once it has one.

    Args:
        options: The simulation's options (``backend``).
        controller: The closed loop.
        integrator: Its integrator.
        like: (B, ...) a tensor of the state's dtype and device, a row per run (one run on the
            CPU gets the single-row kernel, :func:`vanet.kernels.cache.for_rows`).

    Raises:
        ArgumentError: ``backend: compiled`` for a closed loop that no kernel covers.
    """

    def __init__(
        self, options: ControlOptions, controller: Controller, integrator: ODEIntegrator, like
    ):
        self.requested = options.backend
        self.kernel: Any = None
        self.compile_seconds: float | None = None
        self.note = "eager (asked for)"
        self.structure: Any = None
        self._key: Any = None
        if self.requested == "eager":
            return
        from vanet.kernels import cache  # deferred: the kernels load inductor when compiling
        from vanet.kernels.control_step import BATCHED, control_key
        from vanet.kernels.control_structure import structure_of

        found = structure_of(controller, integrator)
        if isinstance(found, str):
            if self.requested == "compiled":
                reason = f"compiled, but no kernel covers this closed loop ({found})"
                raise ArgumentError(f"backend {reason}", "backend", reason)
            self.note = f"eager (no kernel: {found})"
            return
        self.structure = found
        batch_key = control_key(found, like.dtype, like.device.type)
        exact = self.requested == "compiled"  # its own kernel; auto: any that serves the run
        self._key, self.kernel = cache.find(batch_key, like.shape[0], BATCHED, exact)
        if self.kernel is not None:
            self.note = "compiled (kernel from the cache)"
        elif self.requested == "auto":
            self.note = "eager (no kernel in the cache; the run would not repay a compile)"

    @property
    def backend(self) -> str:
        """The backend that ran: ``compiled`` once there is a kernel, else ``eager``."""
        return "eager" if self.kernel is None else "compiled"

    def compile(self, why: str) -> None:
        """Load or compile the kernel now (blocking); ``why`` goes into :attr:`note`."""
        from vanet.kernels import cache
        from vanet.kernels.control_step import BATCHED, example_inputs, step_function

        s = self.structure
        cpu = time.process_time()
        before = cache.STATS["compiled"]
        self.kernel = cache.compiled(
            self._key,
            step_function(s),
            example_inputs(s, self._key.dtype, self._key.device, rows=self._key.batch or 2),
            BATCHED,
        )
        if cache.STATS["compiled"] > before:
            records = [e for e in cache.entries() if e.path == self.kernel.path]
            spent = records[0].cpu_seconds if records else None
            self.compile_seconds = time.process_time() - cpu if spent is None else spent
        self.note = f"compiled ({why})"

    def expected_compile_seconds(self) -> float:
        """The compile's expected CPU time [s] (the module docstring's rule).

        The median of the cache's records of kernels of the same plant and integrator, else
        :data:`COMPILE_SECONDS`.
        """
        from vanet.kernels import cache

        s = self.structure
        recorded = [
            e.cpu_seconds
            for e in cache.entries()
            if e.key.get("name") == "control.step"
            and e.cpu_seconds is not None
            and e.key.get("structure", {}).get("plant") == s.plant
            and e.key.get("structure", {}).get("integrator") == s.integrator
        ]
        return statistics.median(recorded) if recorded else COMPILE_SECONDS[s.plant]

    def worth_compiling(self, spent: float, done: float, left: float) -> bool:
        """Whether ``auto`` compiles now: ``spent`` CPU s took the slowest run ``done`` s of its time.

        ``left``: the simulated time still ahead of the slowest run to t_final [s].
        """
        if self.requested != "auto" or self.structure is None or self.kernel is not None:
            return False
        if spent < PROBE_SECONDS or done <= 0:
            return False
        remaining = spent * left / done
        expected = self.expected_compile_seconds()
        if remaining <= REPAY * expected:
            return False
        self.compile(
            f"auto: compiled after {spent:.1f} s of CPU, the eager rest estimated at "
            f"{remaining:.0f} s against a compile of ~{expected:.0f} s"
        )
        return True


__all__ = ["COMPILE_SECONDS", "PROBE_SECONDS", "REPAY", "Plan"]
