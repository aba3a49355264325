"""A per-user cache of compiled kernels: pure tensor functions compiled once, reused by every process.

A kernel is a function of tensors only (no Python state captured, constants as Python floats),
returning a tuple of tensors. :func:`compiled` exports it (``torch.export``) and compiles it ahead
of time into an AOTInductor package (:mod:`vanet.kernels.aot`; C++ through the system compiler:
seconds to minutes of CPU), stores the package in the cache directory and loads it
(milliseconds); a later call with the same :class:`KernelKey`, in this process or another, loads
the stored package instead of compiling. :func:`lookup` loads a stored one without ever
compiling (what ``backend: auto`` asks first).

**Where.** ``$VANET_CACHE_DIR`` if set, else ``$XDG_CACHE_HOME/vanet/kernels``, else
``~/.cache/vanet/kernels`` (:func:`cache_dir`). ``vanet cache`` lists what is there and
``vanet cache --clear`` removes it (:func:`clear`: only the files this module writes).

**The key** (:mod:`vanet.kernels.key`). A package is stored under the digest of everything that
could make it differ: the kernel's name, its structure (a JSON-able description chosen by its
author: link count, joint axes, which points are subsystems, l, integrator, ...), dtype, device
type, batch bucket (or ``dynamic``), the inputs whose first axis is the batch, the inductor
options, torch's version, the CPU's vector instruction set, feature flags and platform, and a
digest of the source of the modules that define the kernel (:attr:`KernelKey.modules`). A
changed kernel or structure therefore never reuses a stale package; it compiles anew beside the
old one.

**Two processes.** A package is written to a temporary file in the cache directory and moved
into place with ``os.replace`` (atomic), so a reader never sees half a file; compiling a key
holds an exclusive ``flock`` on ``<digest>.lock``, so two processes asking for the same key at
once compile it once: the second waits, then loads the first one's package.

**Observable.** :data:`STATS` counts the kernels compiled, loaded from the cache directory and
found in this process's memo; each compile and load is logged on the ``vanet.kernels`` logger.
"""

from __future__ import annotations

import contextlib
import dataclasses
import fcntl
import json
import logging
import os
import tempfile
import time
from collections import Counter
from collections.abc import Callable, Iterator, Mapping, Sequence
from pathlib import Path
from typing import Any, TypeVar

import torch

from vanet.errors import VanetError
from vanet.kernels import aot
from vanet.kernels.key import (
    DIGEST_CHARS,
    FORMAT,
    STACK,
    KernelKey,
    bucket,
    for_rows,
    source_digest,
)

#: The environment variable that names the cache directory.
ENV = "VANET_CACHE_DIR"
#: Compiled (a package built here), loaded (read from the cache directory), memo (this process).
STATS: Counter[str] = Counter()

log = logging.getLogger("vanet.kernels")

_ARTEFACT = ".pt2"
_SUFFIXES = (_ARTEFACT, ".json", ".lock")
_TEMP = ".tmp-"

T = TypeVar("T")


def cache_dir() -> Path:
    """The cache directory: ``$VANET_CACHE_DIR``, ``$XDG_CACHE_HOME/vanet/kernels`` or ``~/.cache/vanet/kernels``."""
    explicit = os.environ.get(ENV)
    if explicit:
        return Path(explicit).expanduser()
    base = os.environ.get("XDG_CACHE_HOME") or str(Path.home() / ".cache")
    return Path(base).expanduser() / "vanet" / "kernels"


class Kernel:
    """A loaded compiled kernel: ``kernel(*tensors) -> list of tensors``.

    Calls the package's runner directly (no pytree flattening), ~2 µs of overhead a call.

    Attributes:
        path: The package's file in the cache directory.
        name: The kernel's name.
        reuses_outputs: Whether a call overwrites the previous call's outputs. A kernel whose
            temporaries live on the stack (:data:`STACK`) returns its outputs in buffers it keeps
            (per thread) and fills anew on each call, after it has read its inputs: an output
            may be fed back as the next call's input, but one kept past the next call must be
            copied first.
    """

    def __init__(self, path: Path, name: str, reuses_outputs: bool = False):
        self.path, self.name, self.reuses_outputs = path, name, reuses_outputs
        self._run = _runner(path).run

    def __call__(self, *inputs: torch.Tensor) -> list[torch.Tensor]:
        """The kernel's outputs, in the order its function returns them."""
        return self._run(list(inputs))

    def __repr__(self) -> str:
        return f"Kernel({self.name!r}, {self.path.name!r})"


def _runner(path: Path) -> Any:
    """The package's C++ runner, the ``loader`` that ``aoti_load_package`` wraps.

    Made directly (milliseconds): ``aoti_load_package`` first imports inductor and reads the
    archive's other contents, ~3 s of a process's start. Where this torch has no such class,
    through ``aoti_load_package``.
    """
    make = getattr(getattr(torch._C, "_aoti", None), "AOTIModelPackageLoader", None)
    if make is None:
        from torch._inductor import aoti_load_package  # deferred: inductor is slow to import

        return aoti_load_package(str(path)).loader
    # the package's model "model", not single-threaded, one runner, on the current device
    return make(str(path), "model", False, 1, -1)


_MEMO: dict[str, Kernel] = {}


def _path(digest: str) -> Path:
    return cache_dir() / f"{digest}{_ARTEFACT}"


def lookup(key: KernelKey, batched: Sequence[bool | int] = ()) -> Kernel | None:
    """The kernel of ``key`` if this process has it or the cache directory holds it; never compiles."""
    digest = key.digest(batched)
    if digest in _MEMO:
        STATS["memo"] += 1
        return _MEMO[digest]
    path = _path(digest)
    if not path.is_file():
        return None
    try:
        kernel = _load(path, key)
    except Exception as exc:  # a package this torch cannot read: compiled anew by compiled()
        log.warning("kernel %s: could not load %s (%s)", key.name, path, exc)
        return None
    _MEMO[digest] = kernel
    return kernel


def find(
    key: KernelKey, rows: int, batched: Sequence[bool | int] = (), exact: bool = False
) -> tuple[KernelKey, Kernel | None]:
    """The key a run of ``rows`` rows compiles (:func:`for_rows`), and the cached kernel serving it.

    The single-row kernel if the cache holds it; else, unless ``exact``, ``key``'s (a dynamic
    batch serves one row too, at its cost); else None. Never compiles.
    """
    own = for_rows(key, rows)
    found = lookup(own, batched)
    if found is None and own is not key and not exact:
        found = lookup(key, batched)
    return own, found


def _load(path: Path, key: KernelKey) -> Kernel:
    start = time.perf_counter()
    kernel = Kernel(path, key.name, reuses_outputs=bool(key.options.get(aot.STACK_OPTION)))
    STATS["loaded"] += 1
    log.info("kernel %s: loaded %s in %.3f s", key.name, path.name, time.perf_counter() - start)
    return kernel


def compiled(
    key: KernelKey,
    function: Callable[..., tuple[torch.Tensor, ...]],
    example_inputs: Sequence[torch.Tensor],
    batched: Sequence[bool | int] = (),
) -> Kernel:
    """The kernel of ``key``: from this process's memo, else the cache directory, else compiled now.

    Args:
        key: What the kernel depends on.
        function: The pure tensor function ``(*tensors) -> tuple of tensors``.
        example_inputs: Inputs of the shapes, dtypes and device it will be called with (for a
            batch bucket, ``key.batch`` rows in the batched ones).
        batched: Per input, its batch axis (True: the first; an int: that axis; False: none):
            with ``key.batch`` None, that axis is dynamic (any number of rows >= 1; give at least
            two rows in the examples).

    Raises:
        VanetError: Exporting or compiling failed (a missing C++ compiler, an unsupported
            operation), with the first line of the reason.
    """
    found = lookup(key, batched)
    if found is not None:
        return found
    digest = key.digest(batched)
    description = key.description(batched)

    def produce(path: Path) -> dict[str, Any]:
        dynamic = key.batch is None and any(aot.batch_axis(b) is not None for b in batched)
        log.info("kernel %s: compiling (%s)", key.name, path.name)
        try:
            cost = aot.package(
                function, example_inputs, batched if dynamic else (), key.options, path
            )
        except Exception as exc:
            first = (str(exc).strip().splitlines() or [""])[0]
            raise VanetError(
                f"kernel {key.name}: compiling failed ({type(exc).__name__}: {first})"
            ) from exc
        STATS["compiled"] += 1
        log.info(
            "kernel %s: compiled in %.1f s (%.1f s CPU)",
            key.name,
            cost["wall_seconds"],
            cost["cpu_seconds"],
        )
        return cost

    kernel = artefact(digest, produce, lambda p: _load(p, key), description)
    _MEMO[digest] = kernel
    return kernel


# ----------------------------------------------------------------------------------------------
# The store: atomic writes under a per-key lock


@contextlib.contextmanager
def _locked(digest: str) -> Iterator[None]:
    """An exclusive lock on the key ``digest`` across processes (``flock`` on ``<digest>.lock``)."""
    with open(cache_dir() / f"{digest}.lock", "a") as handle:
        fcntl.flock(handle, fcntl.LOCK_EX)
        try:
            yield
        finally:
            fcntl.flock(handle, fcntl.LOCK_UN)


def _write_atomically(path: Path, write: Callable[[Path], T]) -> T:
    """``write`` into a temporary file beside ``path``, then move it into place (``os.replace``)."""
    handle, name = tempfile.mkstemp(prefix=_TEMP, suffix=path.suffix, dir=path.parent)
    os.close(handle)
    temp = Path(name)
    try:
        result = write(temp)
        os.replace(temp, path)
    finally:
        temp.unlink(missing_ok=True)
    return result


def artefact(
    digest: str,
    produce: Callable[[Path], dict[str, Any]],
    load: Callable[[Path], T],
    description: Mapping[str, Any],
) -> T:
    """The stored artefact ``<digest>.pt2``, produced first if missing (once across processes).

    Under the key's lock: if the artefact is there (another process made it meanwhile) it is
    loaded; else ``produce(path)`` writes it to a temporary path, which is moved into place, and
    a JSON sidecar records ``description`` and what ``produce`` returned (its cost).

    Args:
        digest: The key's digest (the file name stem).
        produce: Writes the artefact to the path it is given; returns JSON-able facts.
        load: Reads an artefact.
        description: What the key stands for (the sidecar's ``key``).
    """
    root = cache_dir()
    root.mkdir(parents=True, exist_ok=True)
    path = _path(digest)
    with _locked(digest):
        if path.is_file():
            try:
                return load(path)
            except Exception as exc:  # unreadable: produced anew below
                log.warning("kernel cache: replacing unreadable %s (%s)", path.name, exc)
        facts = _write_atomically(path, produce)
        sidecar = {"key": dict(description), "created": time.time(), **facts}
        _write_atomically(
            path.with_suffix(".json"), lambda p: p.write_text(json.dumps(sidecar, indent=1))
        )
        return load(path)


# ----------------------------------------------------------------------------------------------
# What is stored, and clearing it


@dataclasses.dataclass(frozen=True)
class Entry:
    """One stored kernel.

    Attributes:
        path: Its package.
        bytes: The package's size.
        key: What its key stands for (:meth:`KernelKey.description`; empty without a sidecar).
        cpu_seconds: The CPU time its compile took (None if unknown) [s].
    """

    path: Path
    bytes: int
    key: Mapping[str, Any]
    cpu_seconds: float | None


def _ours(path: Path) -> bool:
    """Whether ``path`` is a file this module writes (a package, sidecar, lock or temporary file)."""
    name = path.name
    if name.startswith(_TEMP):
        return name.endswith(_SUFFIXES)
    stem, dot, _ = name.partition(".")
    return (
        bool(dot)
        and name.endswith(_SUFFIXES)
        and len(stem) == DIGEST_CHARS
        and all(c in "0123456789abcdef" for c in stem)
    )


def entries() -> list[Entry]:
    """The kernels in the cache directory, oldest first."""
    root = cache_dir()
    if not root.is_dir():
        return []
    found = []
    for path in sorted(root.glob(f"*{_ARTEFACT}"), key=lambda p: p.stat().st_mtime):
        if not _ours(path) or path.name.startswith(_TEMP):
            continue
        try:
            sidecar = json.loads(path.with_suffix(".json").read_text())
        except (OSError, ValueError):
            sidecar = {}
        found.append(
            Entry(path, path.stat().st_size, sidecar.get("key", {}), sidecar.get("cpu_seconds"))
        )
    return found


def clear() -> int:
    """Remove every file this module wrote in the cache directory (nothing else); how many.

    Also forgets this process's memo, so the next use compiles or loads anew.
    """
    _MEMO.clear()
    root = cache_dir()
    if not root.is_dir():
        return 0
    removed = 0
    for path in root.iterdir():
        if path.is_file() and _ours(path):
            path.unlink(missing_ok=True)
            removed += 1
    return removed


__all__ = [
    "ENV",
    "FORMAT",
    "STACK",
    "STATS",
    "Entry",
    "Kernel",
    "KernelKey",
    "artefact",
    "bucket",
    "find",
    "for_rows",
    "cache_dir",
    "clear",
    "compiled",
    "entries",
    "lookup",
    "source_digest",
]
