"""Small linear algebra unrolled over the matrix size: what a compiled kernel uses instead of LAPACK.

A batch of small matrices is a (B, m, m) tensor; the loops over m (the arm's joints, m <= ~10)
are unrolled at trace time, each step a few element-wise operations and reductions over the batch,
so that inductor fuses them into the kernel's loops (a LAPACK call would be a library call per
evaluation, and slow under AOTInductor's C++ wrapper).

- :func:`cholesky_solve`: A x = b for a symmetric positive definite A (the mass matrix M).
- :func:`lu_factor`, :func:`lu_solve`: A x = b for a general A by Gaussian elimination with
  partial pivoting (the Rosenbrock methods' matrix), the factors reused for several b.
"""

from __future__ import annotations

from typing import NamedTuple

import torch


def _put(x: torch.Tensor, k: int, value: torch.Tensor) -> torch.Tensor:
    """``x`` (B, m) with column k replaced by ``value`` (B,)."""
    return torch.where(torch.arange(x.shape[-1], device=x.device) == k, value[:, None], x)


def cholesky_solve(a: torch.Tensor, b: torch.Tensor) -> torch.Tensor:
    """The solution x of A x = b for symmetric positive definite A, by an unrolled Cholesky.

    Args:
        a: (B, m, m); only the lower triangle is read.
        b: (B, m).

    Returns:
        x, (B, m).
    """
    m = a.shape[-1]
    cols: list[torch.Tensor] = []  # L's columns, (B, m), zero above the diagonal
    for j in range(m):
        v = a[:, :, j]
        for col in cols:
            v = v - col * col[:, j : j + 1]
        below = (torch.arange(m, device=a.device) >= j).to(a.dtype)
        cols.append(v * below / v[:, j : j + 1].sqrt())
    z = b
    out: list[torch.Tensor] = []
    for k, col in enumerate(cols):  # L z = b, a column at a time
        zk = z[:, k] / col[:, k]
        out.append(zk)
        z = z - col * zk[:, None]
    x = torch.stack(out, -1)
    low = torch.stack(cols, -1)  # (B, m, m), L
    for k in reversed(range(m)):  # Lᵀ x = z: row k of Lᵀ is column k of L
        xk = (x[:, k] - (low[:, k + 1 :, k] * x[:, k + 1 :]).sum(-1)) / low[:, k, k]
        x = _put(x, k, xk)
    return x


class LU(NamedTuple):
    """The factors of :func:`lu_factor`: P A = L U, unit lower L and upper U in one square.

    Attributes:
        factors: (B, n, n): U on and above the diagonal, L's multipliers below it.
        order: (B, n) the rows of A in the order of P A.
    """

    factors: torch.Tensor
    order: torch.Tensor


def lu_factor(a: torch.Tensor) -> LU:
    """Gaussian elimination with partial pivoting, unrolled over the columns: ``P A = L U``.

    At column k the row (at or below k) with the largest magnitude there becomes the pivot row
    (per batch row: an argmax and a swap by one-hot masks).

    Args:
        a: (B, n, n).
    """
    b, n, _ = a.shape
    rows = torch.arange(n, device=a.device)
    order = rows.expand(b, n)
    f = a
    for k in range(n):
        size = f[:, :, k].abs().masked_fill(rows < k, -1.0)  # rows above k are done
        p = size.argmax(-1)  # (B,)
        top, pivot = f[:, k, :], f.gather(1, p[:, None, None].expand(b, 1, n))[:, 0]
        at_k, at_p = (rows == k)[None, :], rows[None, :] == p[:, None]  # (1, n), (B, n)
        f = torch.where(
            at_k[..., None], pivot[:, None], torch.where(at_p[..., None], top[:, None], f)
        )
        ok, op = order[:, k], order.gather(1, p[:, None])[:, 0]
        order = torch.where(at_k, op[:, None], torch.where(at_p, ok[:, None], order))
        later = (rows > k).to(a.dtype)
        mult = f[:, :, k] / f[:, k : k + 1, k] * later  # (B, n): the multipliers, 0 up to row k
        f = f - mult[:, :, None] * (f[:, k, :] * later)[:, None, :]  # rows and columns after k
        f = torch.where((rows[:, None] > k) & (rows[None, :] == k), mult[:, :, None], f)
    return LU(f, order)


def lu_solve(lu: LU, b: torch.Tensor) -> torch.Tensor:
    """The solution x (B, n) of A x = b (B, n) from :func:`lu_factor`'s factors of A."""
    f = lu.factors
    n = f.shape[-1]
    x = b.gather(1, lu.order)  # P b
    for k in range(n):  # L z = P b
        x = x - f[:, :, k] * (torch.arange(n, device=b.device) > k).to(b.dtype) * x[:, k : k + 1]
    out = x
    for k in reversed(range(n)):  # U x = z
        xk = (out[:, k] - (f[:, k, k + 1 :] * out[:, k + 1 :]).sum(-1)) / f[:, k, k]
        out = _put(out, k, xk)
    return out


__all__ = ["LU", "cholesky_solve", "lu_factor", "lu_solve"]
