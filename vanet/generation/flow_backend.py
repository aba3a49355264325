"""Which loop runs a generation: eager, or a compiled kernel (``solver.backend``).

- ``eager``: the reference loop of :class:`~vanet.generation.Generator`.
- ``compiled``: the kernel of the run's structure (:func:`vanet.generation.kernel_spec.spec_of`)
  from the per-user cache (:mod:`vanet.kernels.cache`), compiled first if it is not there; a run
  no kernel covers is refused (one line naming the reason).
- ``auto`` (the default): the kernel if the cache already holds it for this structure and dtype,
  or if the batch has at least :data:`AUTO_BATCH` elements (the eager loop would then take longer
  than compiling); otherwise eager. So a shipped config's default run never waits for a compile
  that would not repay itself, and a compiled kernel, once there, serves every later run of the
  structure (any batch size: the batch axis is dynamic).
"""

from __future__ import annotations

import dataclasses
from typing import Any

import torch

from vanet.errors import ConfigError, VanetError
from vanet.generation.kernel_spec import spec_of
from vanet.kernels import cache
from vanet.kernels.flow_kernel import build
from vanet.kernels.flow_spec import FlowSpec

#: ``auto`` compiles a missing kernel for batches of at least this many elements: there the eager
#: loop takes minutes (benchmarks/results/generation.md), a compile well under one.
AUTO_BATCH = 4096
#: The kernel's name in the cache.
NAME = "generation.flow"
#: The modules whose source defines the kernel (their digest is part of the cache key).
MODULES = (
    "vanet.kernels.flow_columns",
    "vanet.kernels.flow_equations",
    "vanet.kernels.flow_kernel",
    "vanet.kernels.flow_kinematics",
    "vanet.kernels.flow_spec",
    "vanet.kernels.flow_steps",
)
#: inductor options: large fused loops (fewer buffers at small batches; measured faster at B = 1 and 1024 than the default 64).
OPTIONS = {"max_fusion_size": 512}
#: Every input of the kernel has the batch on its first axis (dynamic).
BATCHED = (True,) * 11


@dataclasses.dataclass(frozen=True)
class Choice:
    """The loop a run takes.

    Attributes:
        backend: ``eager`` or ``compiled``.
        kernel: The compiled kernel (``compiled``), else None.
        spec: Its structure (``compiled``), else None.
        reason: Why (one line, for the run's summary).
    """

    backend: str
    kernel: Any = None
    spec: FlowSpec | None = None
    reason: str = ""


def choose(generator: Any, theta0: torch.Tensor) -> Choice:
    """The loop of ``generator`` (a :class:`~vanet.generation.Generator`) for θ(0) (B, m).

    Raises:
        ConfigError: ``backend: compiled`` for a run no kernel covers, or a failed compile.
    """
    wanted = generator.solver.backend
    if wanted == "eager":
        return Choice("eager", reason="solver.backend: eager")
    memo = generator.__dict__.setdefault("_kernels", {})
    where = (theta0.dtype, theta0.device.type)
    if where in memo:  # a generator's structure is fixed: its kernel, once found, stays
        return memo[where]
    choice = _choose(generator, theta0, wanted)
    if choice.kernel is not None:
        memo[where] = dataclasses.replace(choice, reason=_CACHED)
    return choice


_CACHED = "the kernel of this structure, from the cache"


def _choose(generator: Any, theta0: torch.Tensor, wanted: str) -> Choice:
    """:func:`choose` without the generator's memo."""
    spec = spec_of(generator)
    if isinstance(spec, str):
        if wanted == "compiled":
            raise ConfigError(f"solver.backend: compiled: no kernel covers this run ({spec})")
        return Choice("eager", reason=f"auto: no kernel covers this run ({spec})")
    key = cache.KernelKey(
        name=NAME,
        structure=spec.describe(),
        dtype=theta0.dtype,
        device=theta0.device.type,
        batch=None,
        modules=MODULES,
        options=OPTIONS,
    )
    found = cache.lookup(key, BATCHED)
    if found is not None:
        return Choice("compiled", found, spec, _CACHED)
    b = theta0.reshape(-1, theta0.shape[-1]).shape[0]
    if wanted == "auto" and b < AUTO_BATCH:
        return Choice(
            "eager",
            reason=f"auto: no kernel cached for this structure and {b} < {AUTO_BATCH} elements "
            "(solver.backend: compiled compiles one)",
        )
    try:
        kernel = cache.compiled(key, build(spec), examples(spec, theta0), BATCHED)
    except VanetError as exc:
        if wanted == "compiled":
            raise ConfigError(f"solver.backend: compiled: {exc}") from exc
        return Choice("eager", reason=f"auto: {exc}")
    return Choice("compiled", kernel, spec, "the kernel of this structure, compiled now")


def examples(spec: FlowSpec, like: torch.Tensor) -> list[torch.Tensor]:
    """Inputs of the kernel's shapes and dtypes, two elements (the batch axis is dynamic)."""
    m, n, l = spec.m, spec.n, spec.l
    steps = torch.zeros(2, dtype=torch.int64, device=like.device)
    return [
        like.new_zeros(2, m + n),
        like.new_zeros(2),
        like.new_zeros(2),
        steps,
        steps.clone(),
        torch.ones(2, dtype=torch.bool, device=like.device),
        like.new_zeros(2, m),
        like.new_ones(2, m),
        like.new_zeros(2, n, spec.anchor_width),
        like.new_ones(2, n, l),
        like.new_ones(2, n),
    ]
