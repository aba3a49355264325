"""Compiled kernels: pure tensor functions, compiled ahead of time and cached per user.

- :mod:`vanet.kernels.cache`: the per-user cache of compiled kernels (where it is, the key, the
  atomic and locked store, listing and clearing it; ``vanet cache``).

The eager implementations (:mod:`vanet.generation`, :mod:`vanet.control`) stay the reference and
the readable statement of the paper; a kernel computes the same steps and is checked against them
(``docs/kernels.md``).
"""

from vanet.kernels.cache import (
    Entry,
    Kernel,
    KernelKey,
    bucket,
    cache_dir,
    clear,
    compiled,
    entries,
    lookup,
)

__all__ = [
    "Entry",
    "Kernel",
    "KernelKey",
    "bucket",
    "cache_dir",
    "clear",
    "compiled",
    "entries",
    "lookup",
]
