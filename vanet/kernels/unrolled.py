"""Small linear algebra unrolled over columns: what a compiled kernel uses instead of LAPACK.

A kernel holds a small matrix as a square list of columns, ``a[i][j]`` a (B,) tensor (one entry
for every row of a batch), and a vector as a list of (B,) tensors. Element-wise operations only,
so inductor fuses them into the kernel's loops (a LAPACK call would be a library call per
evaluation, and slow under AOTInductor's C++ wrapper). The sizes are the arm's joints (m <= ~10).

- :func:`cholesky_solve`: A x = b for a symmetric positive definite A (the mass matrix M).
- :func:`lu_factor`, :func:`lu_solve`: A x = b for a general A by Gaussian elimination with
  partial pivoting (the Rosenbrock methods' matrix), the factors reused for several b.
"""

from __future__ import annotations

from typing import NamedTuple

import torch

Columns = list[torch.Tensor]
Matrix = list[list[torch.Tensor]]


def cholesky_solve(a: Matrix, b: Columns) -> Columns:
    """The solution x of A x = b for symmetric positive definite A, by an unrolled Cholesky factorisation.

    Args:
        a: (m, m) entries, each (B,); only the lower triangle a[i][j], i >= j, is read.
        b: (m,) entries, each (B,).

    Returns:
        x, (m,) entries, each (B,).
    """
    m = len(b)
    low: dict[tuple[int, int], torch.Tensor] = {}
    for j in range(m):
        s = a[j][j]
        for k in range(j):
            s = s - low[j, k] * low[j, k]
        low[j, j] = s.sqrt()
        for i in range(j + 1, m):
            s = a[i][j]
            for k in range(j):
                s = s - low[i, k] * low[j, k]
            low[i, j] = s / low[j, j]
    z: Columns = []
    for i in range(m):  # L z = b
        s = b[i]
        for k in range(i):
            s = s - low[i, k] * z[k]
        z.append(s / low[i, i])
    x: Columns = list(z)
    for i in reversed(range(m)):  # Lᵀ x = z
        s = z[i]
        for k in range(i + 1, m):
            s = s - low[k, i] * x[k]
        x[i] = s / low[i, i]
    return x


class LU(NamedTuple):
    """The factors of :func:`lu_factor`: P A = L U, unit lower L and upper U in one square.

    Attributes:
        factors: (m, m) entries: U on and above the diagonal, L's multipliers below it.
        swaps: For each column k, the (i, mask) row exchanges made: rows k and i were exchanged
            where ``mask`` (B,) is True.
    """

    factors: Matrix
    swaps: list[list[tuple[int, torch.Tensor]]]


def lu_factor(a: Matrix) -> LU:
    """Gaussian elimination with partial pivoting, unrolled: ``P A = L U`` per row of the batch.

    At column k every row i > k is compared with the current pivot and exchanged with it where
    its entry is larger in magnitude, so the pivot ends as the largest entry of the column (per
    batch row, by ``torch.where``).

    Args:
        a: (m, m) entries, each (B,).
    """
    m = len(a)
    f = [list(row) for row in a]
    swaps: list[list[tuple[int, torch.Tensor]]] = []
    for k in range(m):
        done = []
        for i in range(k + 1, m):
            larger = f[i][k].abs() > f[k][k].abs()
            for j in range(k, m):  # the columns before k hold multipliers, exchanged too
                f[k][j], f[i][j] = (
                    torch.where(larger, f[i][j], f[k][j]),
                    torch.where(larger, f[k][j], f[i][j]),
                )
            for j in range(k):
                f[k][j], f[i][j] = (
                    torch.where(larger, f[i][j], f[k][j]),
                    torch.where(larger, f[k][j], f[i][j]),
                )
            done.append((i, larger))
        swaps.append(done)
        for i in range(k + 1, m):
            f[i][k] = f[i][k] / f[k][k]
            for j in range(k + 1, m):
                f[i][j] = f[i][j] - f[i][k] * f[k][j]
    return LU(f, swaps)


def lu_solve(lu: LU, b: Columns) -> Columns:
    """The solution x of A x = b from :func:`lu_factor`'s factors of A."""
    m = len(b)
    x = list(b)
    for k in range(m):  # P b, the exchanges in the order they were made
        for i, larger in lu.swaps[k]:
            x[k], x[i] = torch.where(larger, x[i], x[k]), torch.where(larger, x[k], x[i])
    f = lu.factors
    for i in range(m):  # L z = P b
        for k in range(i):
            x[i] = x[i] - f[i][k] * x[k]
    for i in reversed(range(m)):  # U x = z
        for k in range(i + 1, m):
            x[i] = x[i] - f[i][k] * x[k]
        x[i] = x[i] / f[i][i]
    return x


def matvec(a: Matrix, x: Columns) -> Columns:
    """A x, (m,) entries from (m, n) and (n,)."""
    out = []
    for row in a:
        s = row[0] * x[0]
        for aij, xj in zip(row[1:], x[1:]):
            s = s + aij * xj
        out.append(s)
    return out


def columns(x: torch.Tensor) -> Columns:
    """The columns of (B, d) as d tensors (B,)."""
    return list(x.unbind(-1))


def matrix(x: torch.Tensor) -> Matrix:
    """The entries of (B, r, c) as r lists of c tensors (B,)."""
    return [list(row.unbind(-1)) for row in x.unbind(-2)]


__all__ = ["LU", "cholesky_solve", "columns", "lu_factor", "lu_solve", "matrix", "matvec"]
