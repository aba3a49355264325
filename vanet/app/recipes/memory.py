"""How much memory a batch needs, estimated from its config before anything is allocated.

A batch of B goals (``generation.goals``/``random_goals``, ``control.goals``/``random_goals``)
holds, per goal, the integrator's working state and the recorded samples; at the documented
maximum of 10⁷ goals that is tens of gigabytes, which an ordinary machine does not have (the run
died in ``can't allocate memory`` or ``std::bad_alloc``, or was killed by the kernel).
:func:`check_batch` refuses a batch whose estimate exceeds the memory this machine has available,
naming the key, the estimate and the most goals that fit.

The estimates are the peak resident memory per goal, measured (the difference of the peak RSS of
two batch sizes, over the goals between them; docs/troubleshooting.md) and fitted to the sizes of the
config: for generation 188 + (4.5 + 2.3 r) R floats of 8 bytes per goal, R the floats of one
recorded sample (s, θ, δ, the points, targets and weights, E, λ, V, A) and r = 2 samples (the
first and the last, the fewest any run records: a lower bound for ``record: full``), plus 65 m
floats for a URDF arm (its joint frames); for control 20 + 231 n floats per goal (the per-run
gains, targets and the first and last samples; fig12a and fig14a), plus 2830 m for a URDF plant
(its frames, inertias and the step's Jacobian; iiwa14_control). A batch refused would not have
fitted; one accepted may still need more (a ``record: full`` run records every step).
"""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any

from vanet.errors import ConfigError

#: Bytes of a float64.
_F64 = 8


def available_memory() -> int | None:
    """The memory this process may still use [bytes], or None where it cannot be read.

    The system's available memory (``MemAvailable``), bounded by a cgroup's limit (a container).
    """
    found: list[int] = []
    try:
        for line in Path("/proc/meminfo").read_text().splitlines():
            if line.startswith("MemAvailable:"):
                found.append(int(line.split()[1]) * 1024)
    except (OSError, ValueError, IndexError):
        pass
    for limit, usage in (
        ("/sys/fs/cgroup/memory.max", "/sys/fs/cgroup/memory.current"),
        (
            "/sys/fs/cgroup/memory/memory.limit_in_bytes",
            "/sys/fs/cgroup/memory/memory.usage_in_bytes",
        ),
    ):
        try:
            cap = Path(limit).read_text().strip()
            if cap != "max" and int(cap) < 2**60:
                found.append(int(cap) - int(Path(usage).read_text()))
        except (OSError, ValueError):
            continue
    return min(found) if found else None


def generation_bytes(cfg: Any) -> int:
    """Estimated peak memory per goal of a generation batch of ``cfg`` [bytes]."""
    arm = cfg.arm.build()
    m, n, l = arm.n_joints, len(cfg.points), arm.task_dim
    sample = 3 + 2 * m + 2 * n + 3 * n * l  # s, V, A; θ, δ; E, λ; points, targets, weights
    floats = 188 + (4.5 + 2.3 * 2) * sample
    if cfg.arm.backend == "urdf":
        floats += 65 * m
    return int(floats * _F64)


def control_bytes(cfg: Any) -> int:
    """Estimated peak memory per goal of a control batch of ``cfg`` [bytes]."""
    m, n = cfg.arm.n_joints, len(cfg.points)
    floats = 20 + 231 * n  # the per-run gains, targets and samples
    if cfg.arm.backend == "urdf":
        floats += 2830 * m  # the chain's frames, inertias and the step's Jacobian
    return int(floats * _F64)


def check_batch(key: str, goals: int, per_goal: int, available: int | None = None) -> None:
    """Refuse a batch of ``goals`` needing ``per_goal`` bytes each above the available memory.

    Args:
        key: The config key that asks for the batch (``generation.random_goals``).
        goals: B.
        per_goal: The estimate per goal [bytes].
        available: The memory available [bytes] (default: :func:`available_memory`).

    Raises:
        ConfigError: The batch needs more than ``available``.
    """
    free = available_memory() if available is None else available
    need = goals * per_goal
    if free is None or need <= free:
        return
    raise ConfigError(
        f"{key}: {goals} goals need about {_size(need)} of memory ({_size(per_goal)} each); "
        f"this machine has {_size(free)} available, enough for about {_count(free // per_goal)} "
        "goals"
    )


def check_generation(cfg: Any) -> None:
    """Refuse a generation batch (``generation.goals``/``random_goals``) this machine cannot hold."""
    gen = cfg.generation
    if gen.goals or gen.random_goals:
        key = "generation.goals" if gen.goals else "generation.random_goals"
        check_batch(key, len(gen.goals) or gen.random_goals, generation_bytes(cfg))


def check_control(cfg: Any) -> None:
    """Refuse a control batch (``control.goals``/``random_goals``) this machine cannot hold."""
    ctl = cfg.control
    if ctl.goals or ctl.random_goals:
        key = "control.goals" if ctl.goals else "control.random_goals"
        check_batch(key, len(ctl.goals) or ctl.random_goals, control_bytes(cfg))


def _size(n: float) -> str:
    for unit, scale in (("GB", 1e9), ("MB", 1e6), ("kB", 1e3)):
        if n >= scale:
            return f"{n / scale:.3g} {unit}"
    return f"{int(n)} B"


def _count(n: int) -> str:
    if n < 10_000:
        return str(n)
    digits = 10 ** (int(math.log10(n)) - 1)
    return f"{n // digits * digits:,}"


__all__ = [
    "available_memory",
    "check_batch",
    "check_control",
    "check_generation",
    "control_bytes",
    "generation_bytes",
]
