"""What a compiled kernel depends on: :class:`KernelKey`, whose digest names its package.

A package is stored under the digest of everything that could make it differ (the cache's
module docstring lists it, :meth:`KernelKey.description` writes it): among them the source of
the modules that define the kernel, read once a process (:func:`source_digest`), and the CPU's
description, from ATen and ``/proc/cpuinfo`` without importing inductor. :func:`for_rows` and
:func:`bucket` say which key a run of a given number of rows compiles.
"""

from __future__ import annotations

import dataclasses
import functools
import hashlib
import importlib.util
import json
import platform
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import torch

from vanet.errors import VanetError
from vanet.kernels import aot

#: The layout of what the cache stores; part of every key.
FORMAT = 1
#: The inductor option that vectorizes a loop's remainder (its last elements short of a whole
#: vector) with masked loads and stores instead of scalar code.
TAIL_OPTION = "cpp.enable_loop_tail_vec"
#: inductor options of a single-row kernel (:func:`for_rows`): temporaries as C++ stack arrays,
#: and the remainders vectorized (its loops run over joints and coordinates, 2 to 12 long: all
#: remainder), whatever the batch kernel of its key does with them.
STACK = {aot.STACK_OPTION: True, TAIL_OPTION: True}

#: Hex characters of a package's file name stem (:meth:`KernelKey.digest`).
DIGEST_CHARS = 24


def source_digest(modules: Sequence[str]) -> str:
    """A digest of the source files of the named modules (``vanet.kernels.control_step``, ...).

    Each file is read once a process (:func:`_source`), so a key describes the code this process
    runs even if the file is edited while it runs (a package compiled from the old code must not
    be stored under the new code's digest); the kernels' backends ask as they are imported.

    Raises:
        VanetError: A module has no source file.
    """
    sha = hashlib.sha256()
    for name in sorted(set(modules)):
        sha.update(name.encode() + b"\0" + _source(name) + b"\0")
    return sha.hexdigest()


@functools.cache
def _source(name: str) -> bytes:
    """The source file of module ``name``, as first read in this process."""
    spec = importlib.util.find_spec(name)
    if spec is None or spec.origin is None or not spec.origin.endswith(".py"):
        raise VanetError(f"kernel cache: module {name!r} has no Python source to digest")
    return Path(spec.origin).read_bytes()


def for_rows(key: KernelKey, rows: int) -> KernelKey:
    """The key of the kernel a run of ``rows`` rows compiles: ``key``, or its single-row kernel.

    One row on the CPU gets a kernel of a static batch of one whose temporaries are arrays on
    the stack (:data:`STACK`; inductor places only static CPU buffers there). A dynamic batch's
    kernel allocates every temporary (~100 in a step) as a tensor on each call, which is most of
    a one-row call's time: a fig12a control step 80-120 µs against 8 µs, a fig8a flow iteration
    17 µs against 5 µs (benchmarks/results/generation_kernels.md, control.md).
    """
    if rows != 1 or key.batch is not None or key.device != "cpu":
        return key
    return dataclasses.replace(key, batch=1, options={**key.options, **STACK})


def bucket(batch: int) -> int:
    """The batch bucket of ``batch`` rows: the next power of two (a kernel of that size serves all)."""
    if batch < 1:
        raise VanetError(f"kernel cache: a batch needs at least one row, got {batch}")
    return 1 << (batch - 1).bit_length()


@functools.cache
def _platform() -> dict[str, str]:
    """What a compiled CPU package depends on beyond torch: the machine, its vector ISA and CPU.

    The package's C++ is compiled for this CPU (``-march=native``), so the CPU's feature flags
    (Linux: ``/proc/cpuinfo``; elsewhere the processor's name) are in the key beside ATen's
    vector capability. Neither asks inductor, whose import and ISA probe (it compiles test
    programs) cost ~3 s of a process's start.
    """
    return {
        "machine": platform.machine(),
        "system": platform.system(),
        "isa": torch.backends.cpu.get_cpu_capability(),
        "cpu": _cpu_features(),
    }


def _cpu_features() -> str:
    """A digest of the CPU's feature flags (Linux), else the processor's name."""
    try:
        with open("/proc/cpuinfo") as info:
            flags = next((ln for ln in info if ln.startswith(("flags", "Features"))), "")
    except OSError:
        flags = ""
    text = " ".join(sorted(flags.partition(":")[2].split())) or platform.processor()
    return hashlib.sha256(text.encode()).hexdigest()[:16]


@dataclasses.dataclass(frozen=True)
class KernelKey:
    """What a compiled kernel depends on (its package is stored under :attr:`digest`).

    Args:
        name: The kernel's name, e.g. ``control.step``.
        structure: A JSON-able description of what the kernel was generated for (link count,
            joint axes, subsystems' points, l, integrator, ...): its author's choice, as long as
            two structures that generate different code describe differently.
        dtype: The floating type of its tensors.
        device: The device type (``cpu``, ``cuda``).
        batch: The batch bucket (rows of every batched input), or None for a dynamic batch.
        modules: The modules whose source defines the kernel (their digest is in the key).
        options: inductor options for the compile (``aoti_compile_and_package``'s configs).
    """

    name: str
    structure: Mapping[str, Any]
    dtype: torch.dtype
    device: str = "cpu"
    batch: int | None = None
    modules: tuple[str, ...] = ()
    options: Mapping[str, Any] = dataclasses.field(default_factory=dict)

    def description(self, batched: Sequence[bool | int] = ()) -> dict[str, Any]:
        """Everything the key stands for, as JSON-able values (the sidecar's ``key``)."""
        return {
            "format": FORMAT,
            "name": self.name,
            "structure": json.loads(json.dumps(self.structure, sort_keys=True)),
            "dtype": str(self.dtype).removeprefix("torch."),
            "device": self.device,
            "batch": "dynamic" if self.batch is None else self.batch,
            # True: the first axis (the form of the earlier keys); an int: that axis
            "batched": [b if type(b) is int else bool(b) for b in batched],
            "options": json.loads(json.dumps(self.options, sort_keys=True)),
            "torch": torch.__version__,
            "platform": _platform() if self.device == "cpu" else {"machine": platform.machine()},
            "sources": source_digest(self.modules) if self.modules else "",
        }

    def digest(self, batched: Sequence[bool | int] = ()) -> str:
        """The file name stem of this key's package: a digest of :meth:`description`."""
        text = json.dumps(self.description(batched), sort_keys=True)
        return hashlib.sha256(text.encode()).hexdigest()[:DIGEST_CHARS]


__all__ = ["DIGEST_CHARS", "FORMAT", "STACK", "KernelKey", "bucket", "for_rows", "source_digest"]
