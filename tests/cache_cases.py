"""A trivial kernel for the cache tests, importable by the second process they start.

Not a test module: test_kernel_cache and its subprocess import it (test modules never import one
another).
"""

from __future__ import annotations

import torch

from vanet.kernels.cache import KernelKey

F64 = torch.float64


def axpy(a: torch.Tensor, x: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
    """A small pure tensor function to compile."""
    return (a[:, None] * x.sin() + 1.0, x.sum(-1))


TRIVIAL = KernelKey("test.axpy", {"columns": 3}, F64, batch=None, modules=("cache_cases",))
