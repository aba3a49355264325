"""Which loop runs a generation: eager, or a compiled kernel (``solver.backend``).

- ``eager``: the reference loop of :class:`~vanet.generation.Generator`.
- ``compiled``: the kernel of the run's structure (:func:`vanet.generation.kernel_spec.spec_of`)
  from the per-user cache (:mod:`vanet.kernels.cache`), compiled first if it is not there; a run
  no kernel covers is refused (one line naming the reason).
- ``auto`` (the default): the kernel if the cache already holds it for this structure and dtype;
  otherwise the eager loop, which hands the rest of the run over to the kernel (compiling it)
  once it has spent :data:`SWITCH_AFTER` seconds of CPU, about what a compile costs. This is the
  rent-or-buy rule: a run that ends sooner never waits for a compile, and a longer one costs at
  most about twice what it would with the kernel from the start (the eager part, then the
  compile, then the kernel). A compiled kernel, once in the cache, serves every later run of the
  structure in any process: a batch's kernel (its batch axis is dynamic) any batch size, one
  element's (on the CPU: a static batch of one, its temporaries on the stack, ~3× cheaper an
  iteration; :func:`vanet.kernels.cache.for_rows`) the runs of one element. Under ``auto`` one
  element takes the batch's kernel where the cache holds only that one; ``compiled`` compiles
  its own.
"""

from __future__ import annotations

import dataclasses
import functools
from typing import Any

import torch
from torch.overrides import TorchFunctionMode

from vanet.errors import ConfigError, VanetError
from vanet.generation.kernel_spec import spec_of
from vanet.generation.stop_rule import verdict
from vanet.kernels import cache
from vanet.kernels.flow_columns import BATCH_AXIS, to_kernel
from vanet.kernels.flow_kernel import build
from vanet.kernels.flow_spec import FlowSpec

#: ``auto`` hands a run over to a compiled kernel after the eager loop has spent this much CPU
#: time [s] on it: about the CPU time a compile costs (30-120 s, benchmarks/results/generation.md).
SWITCH_AFTER = 60.0
#: The kernel's name in the cache.
NAME = "generation.flow"
#: The modules whose source defines the kernel (their digest is part of the cache key).
MODULES = (
    "vanet.generation.stop_rule",
    "vanet.kernels.flow_columns",
    "vanet.kernels.flow_equations",
    "vanet.kernels.flow_kernel",
    "vanet.kernels.flow_kinematics",
    "vanet.kernels.flow_spec",
    "vanet.kernels.flow_steps",
)
cache.source_digest(MODULES)  # their sources as imported (above), for every key of this process
#: inductor options: fused groups of up to 512 operations (the default 64 leaves ~100 buffers per
#: call: 26 µs at B = 1 for the planar arm against 12 µs; one group of the whole iteration, 4096,
#: compiles the pose kernel into slower code: 114 µs against 44 µs; benchmarks/results/generation.md).
OPTIONS = {"max_fusion_size": 512}
#: One element's kernel (the single-row kernel) runs as many iterations a call as keep the torch
#: calls of one call within this many: its cost a call is mostly the host's, ~10 µs, and its
#: compile grows with the operations it holds (~15-20 s of CPU a thousand). 4,096 is about one
#: iteration of the pose kernel (iiwa14_pose, 3,913), the largest the shipped configs compile;
#: fig8a's iteration (977) runs 4 a call, fig8c's (2,330) and iiwa14_generate's (2,128) one
#: (benchmarks/results/generation_kernels.md).
CHUNK_OPERATIONS = 4096
#: The most iterations a call of one element's kernel.
MAX_CHUNK = 8
#: Every input of the kernel has the batch on its last axis (dynamic; flow_columns.BATCH_AXIS).
BATCHED = (BATCH_AXIS,) * 12


@dataclasses.dataclass(frozen=True)
class Choice:
    """The loop a run takes.

    Attributes:
        backend: ``eager`` or ``compiled``.
        kernel: The compiled kernel (``compiled``), else None.
        spec: The run's kernel structure, if a kernel covers it.
        key: Its cache key (with ``spec``).
        reason: Why (one line, for the run's summary).
        switch: ``auto`` without a cached kernel: the eager loop may hand the run over
            (:func:`switched`) after :data:`SWITCH_AFTER` s of CPU.
    """

    backend: str
    kernel: Any = None
    spec: FlowSpec | None = None
    key: cache.KernelKey | None = None
    reason: str = ""
    switch: bool = False


def choose(generator: Any, theta0: torch.Tensor) -> Choice:
    """The loop of ``generator`` (a :class:`~vanet.generation.Generator`) for θ(0) (B, m).

    Raises:
        ConfigError: ``backend: compiled`` for a run no kernel covers, or a failed compile.
    """
    wanted = generator.solver.backend
    if wanted == "eager":
        return Choice("eager", reason="solver.backend: eager")
    memo = generator.__dict__.get("_kernels", {})
    where = _where(theta0)
    if where in memo:  # a generator's structure is fixed: its kernel, once found, stays
        return memo[where]
    choice = _choose(generator, theta0, wanted)
    if choice.kernel is not None:
        remember(generator, choice, theta0)
    return choice


def remember(generator: Any, choice: Choice, like: torch.Tensor) -> None:
    """Keep ``generator``'s compiled kernel for its later runs (its structure is fixed)."""
    memo = generator.__dict__.setdefault("_kernels", {})
    memo[_where(like)] = dataclasses.replace(choice, reason=_CACHED)


def _where(like: torch.Tensor) -> tuple[Any, ...]:
    """The memo's key of a run of θ(0) ``like``: dtype, device type, whether it is one element."""
    return like.dtype, like.device.type, like.shape[0] == 1


_CACHED = "the kernel of this structure, from the cache"


def _choose(generator: Any, theta0: torch.Tensor, wanted: str) -> Choice:
    """:func:`choose` without the generator's memo."""
    one = spec_of(generator)  # one iteration a call
    if isinstance(one, str):
        if wanted == "compiled":
            raise ConfigError(f"solver.backend: compiled: no kernel covers this run ({one})")
        return Choice("eager", reason=f"auto: no kernel covers this run ({one})")
    batch_key, rows = _key(one, theta0), theta0.shape[0]
    single = cache.for_rows(batch_key, rows) is not batch_key
    spec = dataclasses.replace(one, chunk=single_row_chunk(one)) if single else one
    own, found = cache.find(_key(spec, theta0), rows, BATCHED, exact=True)
    if found is None and single and wanted == "auto":  # a batch's kernel serves one element too
        found = cache.lookup(batch_key, BATCHED)
        if found is not None:
            return Choice("compiled", found, one, batch_key, _CACHED)
    if found is not None:
        return Choice("compiled", found, spec, own, _CACHED)
    pending = Choice("eager", None, spec, own, _PENDING, switch=True)
    if wanted == "auto":
        return pending
    try:
        return compile_now(pending, theta0, "compiled now")
    except VanetError as exc:
        raise ConfigError(f"solver.backend: compiled: {exc}") from exc


def _key(spec: FlowSpec, like: torch.Tensor) -> cache.KernelKey:
    """The cache key of ``spec``'s kernel of a dynamic batch (:func:`cache.for_rows`: one row's)."""
    return cache.KernelKey(
        name=NAME,
        structure=spec.describe(),
        dtype=like.dtype,
        device=like.device.type,
        batch=None,
        modules=MODULES,
        options=OPTIONS,
    )


@functools.lru_cache(maxsize=64)
def _operations(spec: FlowSpec) -> int:
    """The torch calls one iteration of ``spec``'s kernel makes (run eagerly at W = 2, ~10 ms)."""
    count = [0]

    class Count(TorchFunctionMode):
        def __torch_function__(self, func, types, args=(), kwargs=None):
            count[0] += 1
            return func(*args, **(kwargs or {}))

    inputs = examples(spec, torch.zeros(2, dtype=torch.float64))
    with torch.inference_mode(), Count():
        build(spec, verdict)(*inputs)
    return count[0]


def single_row_chunk(spec: FlowSpec) -> int:
    """Iterations a call of one element's kernel (:data:`CHUNK_OPERATIONS`' rule), 1 to :data:`MAX_CHUNK`."""
    per_iteration = _operations(dataclasses.replace(spec, chunk=1))  # a spec is hashable
    return max(1, min(MAX_CHUNK, CHUNK_OPERATIONS // per_iteration))


_PENDING = (
    f"auto: no kernel of this structure in the cache; the run goes compiled after {SWITCH_AFTER:g} "
    "s of CPU (solver.backend: compiled compiles one now)"
)


def compile_now(choice: Choice, like: torch.Tensor, why: str) -> Choice:
    """The kernel of ``choice``'s structure, compiled now (or loaded if another process has).

    Raises:
        VanetError: The compile failed.
    """
    assert choice.spec is not None and choice.key is not None
    spec = choice.spec
    rows = choice.key.batch or 2
    kernel = cache.compiled(choice.key, build(spec, verdict), examples(spec, like, rows), BATCHED)
    return Choice("compiled", kernel, spec, choice.key, f"the kernel of this structure, {why}")


def switched(choice: Choice, like: torch.Tensor) -> Choice:
    """``auto``'s hand-over: the compiled kernel, or the eager loop on if compiling failed."""
    try:
        return compile_now(choice, like, f"compiled after {SWITCH_AFTER:g} s of CPU eager")
    except VanetError as exc:
        return dataclasses.replace(choice, switch=False, reason=f"auto: {exc}")


def examples(spec: FlowSpec, like: torch.Tensor, rows: int = 2) -> list[torch.Tensor]:
    """Inputs of the kernel's shapes and dtypes, ``rows`` elements (>= 2 for a dynamic batch).

    In the kernel's layout (the batch last, :func:`~vanet.kernels.flow_columns.to_kernel`).
    """
    m, n, l, r = spec.m, spec.n, spec.l, rows
    steps = torch.zeros(r, dtype=torch.int64, device=like.device)
    batch_first = [
        like.new_zeros(r, m + n),
        like.new_zeros(r),
        like.new_zeros(r),
        steps,
        steps.clone(),
        torch.ones(r, dtype=torch.bool, device=like.device),
        like.new_full((r,), float("nan")),
        like.new_zeros(r, m),
        like.new_ones(r, m),
        like.new_zeros(r, n, spec.anchor_width),
        like.new_ones(r, n, l),
        like.new_ones(r, n),
    ]
    return [to_kernel(t) for t in batch_first]
