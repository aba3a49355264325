"""Small linear algebra unrolled over the matrix size: what a compiled kernel uses instead of LAPACK.

A batch of small matrices is an (m, m, B) tensor, the batch last (the control kernels' layout,
:mod:`vanet.kernels.control_plant`); the loops over m (the arm's joints, m <= ~10)
are unrolled at trace time, each step a few element-wise operations and reductions over the batch,
so that inductor fuses them into the kernel's loops (a LAPACK call would be a library call per
evaluation, and slow under AOTInductor's C++ wrapper).

- :func:`cholesky_solve`: A x = b for a symmetric positive definite A (the mass matrix M).
- :func:`inverse`: A⁻¹ of a general A by Gauss-Jordan elimination with partial pivoting (the
  Rosenbrock methods' matrix, solved with several right-hand sides).
"""

from __future__ import annotations

import torch


def _put(x: torch.Tensor, k: int, value: torch.Tensor) -> torch.Tensor:
    """``x`` (m, B) with row k replaced by ``value`` (B,)."""
    return torch.where(torch.arange(x.shape[0], device=x.device)[:, None] == k, value, x)


def cholesky_solve(a: torch.Tensor, b: torch.Tensor) -> torch.Tensor:
    """The solution x of A x = b for symmetric positive definite A, by an unrolled Cholesky.

    Args:
        a: (m, m, B); only the lower triangle is read.
        b: (m, B).

    Returns:
        x, (m, B).
    """
    m = a.shape[0]
    cols: list[torch.Tensor] = []  # L's columns, (m, B), zero above the diagonal
    for j in range(m):
        v = a[:, j]
        for col in cols:
            v = v - col * col[j : j + 1]
        below = (torch.arange(m, device=a.device) >= j).to(a.dtype)[:, None]
        cols.append(v * below / v[j : j + 1].sqrt())
    z = b
    out: list[torch.Tensor] = []
    for k, col in enumerate(cols):  # L z = b, a column at a time
        zk = z[k] / col[k]
        out.append(zk)
        z = z - col * zk
    x = torch.stack(out, 0)
    low = torch.stack(cols, 1)  # (m, m, B), L
    for k in reversed(range(m)):  # Lᵀ x = z: row k of Lᵀ is column k of L
        xk = (x[k] - (low[k + 1 :, k] * x[k + 1 :]).sum(0)) / low[k, k]
        x = _put(x, k, xk)
    return x


def inverse(a: torch.Tensor) -> torch.Tensor:
    """A⁻¹ by Gauss-Jordan elimination with partial pivoting, unrolled over the columns.

    On [A | 1], column k's pivot is the row (at or below k) with the largest magnitude there
    (per batch element: an argmax and an exchange by masks); the pivot row is scaled to 1 at k and
    k eliminated from every other row, so [A | 1] ends as [1 | A⁻¹]. Once per matrix, then every
    solve is one product (the Rosenbrock methods solve with one matrix five times a step).

    Args:
        a: (n, n, B), non-singular.

    Returns:
        (n, n, B).
    """
    n, _, b = a.shape
    rows = torch.arange(n, device=a.device)
    eye = (rows[:, None] == rows[None, :]).to(a.dtype)[..., None]
    f = torch.cat((a, eye.expand(n, n, b)), 1)  # (n, 2n, B)
    for k in range(n):
        size = f[:, k].abs().masked_fill((rows < k)[:, None], -1.0)  # rows above k are done
        p = size.argmax(0)  # (B,)
        top, pivot = f[k], f.gather(0, p[None, None, :].expand(1, 2 * n, b))[0]
        at_k, at_p = (rows == k)[:, None, None], (rows[:, None] == p[None, :])[:, None, :]
        f = torch.where(at_k, pivot[None], torch.where(at_p, top[None], f))
        row = f[k] / f[k, k : k + 1]  # the pivot row, 1 at column k
        f = torch.where(at_k, row[None], f - f[:, k : k + 1] * row[None])
    return f[:, n:]


__all__ = ["cholesky_solve", "inverse"]
