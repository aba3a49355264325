"""``vanet cache``: list the compiled kernels in the per-user cache, or clear it (``--clear``).

The cache is :mod:`vanet.kernels.cache` (where it lives: ``docs/kernels.md``).
"""

from __future__ import annotations

import argparse
import sys

from vanet.kernels import cache

HELP = "list the compiled kernels in the per-user cache, or remove them (--clear)"
#: Shown at the end of ``vanet cache --help`` (and run by tests/test_readme.py).
EXAMPLES = ("vanet cache", "vanet cache --clear")


def add_arguments(p: argparse.ArgumentParser) -> None:
    """``--clear``."""
    p.add_argument(
        "--clear",
        action="store_true",
        help="remove the compiled kernels (only the files vanet wrote there); the next run "
        "that needs one compiles it again",
    )


def describe(entry: cache.Entry) -> str:
    """One line: the kernel's name, structure, dtype, batch, size and compile time."""
    key = entry.key
    structure = ", ".join(f"{k}={v}" for k, v in key.get("structure", {}).items())
    cost = "" if entry.cpu_seconds is None else f", compiled in {entry.cpu_seconds:.0f} s CPU"
    return (
        f"{key.get('name', '?')} [{structure}] {key.get('dtype', '?')} {key.get('device', '?')} "
        f"batch {key.get('batch', '?')}: {entry.bytes / 1e6:.1f} MB{cost} ({entry.path.name})"
    )


def run(args: argparse.Namespace) -> int:
    """List the cache, or clear it."""
    where = cache.cache_dir()
    if args.clear:
        removed = cache.clear()
        print(f"removed {removed} files from {where}", file=sys.stdout)
        return 0
    found = cache.entries()
    print(f"{where}: {len(found)} compiled kernels", file=sys.stdout)
    for entry in found:
        print(f"  {describe(entry)}", file=sys.stdout)
    return 0


__all__ = ["EXAMPLES", "HELP", "add_arguments", "describe", "run"]
