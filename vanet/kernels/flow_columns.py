r"""Column arithmetic for the generation kernels: scalars of a batch, unrolled small algebra.

A kernel works on *columns*: one (W,) tensor per scalar of a batch element (a joint angle, one
entry of a Jacobian), or a Python float where the value is the same for every element (a link
length, a joint axis' component). Python floats are folded when the kernel is traced: a product
with a structural ``0.0`` vanishes, a product with ``1.0`` is the other factor. A compiler then sees
one long sequence of elementwise operations on (W,) tensors, which it fuses into a few loops over
the batch, with no library call for the small matrices (the m × m factorisation is unrolled here).

Matrices are nested lists (rows of columns), vectors are lists.

A kernel's tensors have the batch on their last axis (:data:`BATCH_AXIS`): a (k, W) input is k
contiguous columns, so that the compiler's loops over the batch read and write contiguous memory,
which it vectorizes (with the batch first, every column is strided and inductor keeps the loops
scalar: 1.4-1.7× slower per iteration at W = 1024, benchmarks/results/generation_kernels.md).
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import torch

#: A column (W,) or a constant shared by the batch.
Num = torch.Tensor | float
#: The axis of a kernel's inputs and outputs that holds the batch.
BATCH_AXIS = -1


def _const(x: Num) -> bool:
    return isinstance(x, (int, float))


def add(a: Num, b: Num) -> Num:
    """A + b, folding a constant 0."""
    if _const(a) and a == 0.0:
        return b
    if _const(b) and b == 0.0:
        return a
    return a + b


def sub(a: Num, b: Num) -> Num:
    """A - b, folding a constant 0."""
    if _const(b) and b == 0.0:
        return a
    if _const(a) and a == 0.0:
        return -b
    return a - b


def mul(a: Num, b: Num) -> Num:
    """A b, folding constant 0 and 1."""
    if _const(a):
        if a == 0.0:
            return 0.0
        if a == 1.0:
            return b
    if _const(b):
        if b == 0.0:
            return 0.0
        if b == 1.0:
            return a
    return a * b


def total(xs: Sequence[Num]) -> Num:
    """Σ xs, left to right."""
    out: Num = 0.0
    for x in xs:
        out = add(out, x)
    return out


def dot(xs: Sequence[Num], ys: Sequence[Num]) -> Num:
    """Σ_i x_i y_i."""
    return total([mul(x, y) for x, y in zip(xs, ys)])


def sqrt(x: Num) -> Num:
    """√x."""
    return torch.sqrt(x) if isinstance(x, torch.Tensor) else math.sqrt(x)


def tensor(x: Num) -> torch.Tensor:
    """``x``, which the structure makes a column (not a constant)."""
    assert isinstance(x, torch.Tensor), "a constant where the kernel needs a column"
    return x


def norm(xs: Sequence[Num]) -> Num:
    """|x| of a vector of columns."""
    return sqrt(dot(xs, xs))


def where(cond: torch.Tensor, a: Num, b: Num) -> torch.Tensor:
    """Elementwise ``a`` where ``cond`` else ``b``."""
    return torch.where(cond, a, b)


def as_column(x: Num, like: torch.Tensor) -> torch.Tensor:
    """``x`` as a (W,) column like ``like`` (a constant is broadcast)."""
    if isinstance(x, torch.Tensor):
        return x
    return torch.full_like(like, float(x))


def to_kernel(t: torch.Tensor) -> torch.Tensor:
    """A batch-first tensor (W, ...) in a kernel's layout (..., W), contiguous."""
    return (t.movedim(0, -1) if t.ndim > 1 else t).contiguous()


def columns(t: torch.Tensor) -> list[torch.Tensor]:
    """The k columns (W,) of a (k, W) tensor (the batch on the last axis, :data:`BATCH_AXIS`)."""
    return list(t.unbind(0))


def stack(cols: Sequence[Num], like: torch.Tensor) -> torch.Tensor:
    """Columns (constants broadcast) as a (k, W) tensor (the batch on the last axis)."""
    return torch.stack([as_column(c, like) for c in cols], 0)


# -- small symmetric positive-definite systems -------------------------------------------------


def cholesky(a: Sequence[Sequence[Num]]) -> tuple[list[list[Num]], list[Num]]:
    """The Cholesky factor L (A = L Lᵀ) of an SPD matrix given by its lower triangle.

    Args:
        a: a[i][j] for j <= i (the upper triangle is not read).

    Returns:
        L as rows (L[i][j], j <= i) and the reciprocals 1 / L[j][j].
    """
    m = len(a)
    low: list[list[Num]] = [[0.0] * m for _ in range(m)]
    inv: list[Num] = [0.0] * m
    for j in range(m):
        d = sub(a[j][j], dot(low[j][:j], low[j][:j]))
        low[j][j] = sqrt(d)
        inv[j] = 1.0 / low[j][j]
        for i in range(j + 1, m):
            low[i][j] = mul(sub(a[i][j], dot(low[i][:j], low[j][:j])), inv[j])
    return low, inv


def cholesky_solve(factor: tuple[list[list[Num]], list[Num]], b: Sequence[Num]) -> list[Num]:
    """X with L Lᵀ x = b for the :func:`cholesky` factor."""
    low, inv = factor
    m = len(b)
    z: list[Num] = [0.0] * m
    for i in range(m):
        z[i] = mul(sub(b[i], dot(low[i][:i], z[:i])), inv[i])
    x: list[Num] = [0.0] * m
    for i in reversed(range(m)):
        x[i] = mul(sub(z[i], dot([low[k][i] for k in range(i + 1, m)], x[i + 1 :])), inv[i])
    return x


# -- 3 x 3 matrices and rotations (vanet.arms.rotations in columns) -----------------------------

Mat = list[list[Num]]

#: Below this angle [rad] the rotation coefficients use their series (as vanet.arms.rotations).
SMALL = 1e-4
#: Above this angle [rad] the logarithm reads the axis from the symmetric part.
NEAR_PI = 2.0


def matmul(a: Sequence[Sequence[Num]], b: Sequence[Sequence[Num]]) -> Mat:
    """The product of two small matrices of columns."""
    cols = range(len(b[0]))
    return [[dot(row, [b[k][j] for k in range(len(b))]) for j in cols] for row in a]


def transpose(a: Sequence[Sequence[Num]]) -> Mat:
    """aᵀ."""
    return [list(col) for col in zip(*a)]


def matvec(a: Sequence[Sequence[Num]], v: Sequence[Num]) -> list[Num]:
    """A v."""
    return [dot(row, v) for row in a]


def cross(a: Sequence[Num], b: Sequence[Num]) -> list[Num]:
    """A × b."""
    return [
        sub(mul(a[1], b[2]), mul(a[2], b[1])),
        sub(mul(a[2], b[0]), mul(a[0], b[2])),
        sub(mul(a[0], b[1]), mul(a[1], b[0])),
    ]


def hat(v: Sequence[Num]) -> Mat:
    """[v]×."""
    x, y, z = v
    return [[0.0, -z, y], [z, 0.0, -x], [-y, x, 0.0]]


def vee(r: Sequence[Sequence[Num]]) -> list[Num]:
    """The vector of the antisymmetric part: ½ (r_21 − r_12, r_02 − r_20, r_10 − r_01)."""
    return [
        mul(0.5, sub(r[2][1], r[1][2])),
        mul(0.5, sub(r[0][2], r[2][0])),
        mul(0.5, sub(r[1][0], r[0][1])),
    ]


def _combine(terms: Sequence[tuple[Num, Mat]]) -> Mat:
    """Σ c_i M_i of 3 x 3 matrices."""
    return [[total([mul(c, m[i][j]) for c, m in terms]) for j in range(3)] for i in range(3)]


_EYE: Mat = [[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]]


def _small_angle(t2: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor]:
    """(small, θ safe (1 where small), θ² safe (1 where small)) of θ² (W,)."""
    small = t2 < SMALL**2
    big = torch.where(small, torch.ones_like(t2), t2)
    return small, big.sqrt(), big


def exp(phi: Sequence[torch.Tensor]) -> Mat:
    """Rodrigues' formula exp[φ]× (:func:`vanet.arms.rotations.exp`)."""
    t2 = dot(phi, phi)
    assert isinstance(t2, torch.Tensor)
    small, t, big = _small_angle(t2)
    sinc = where(small, 1 - t2 / 6 + t2 * t2 / 120, torch.sin(t) / t)
    cosc = where(small, 0.5 - t2 / 24 + t2 * t2 / 720, (1 - torch.cos(t)) / big)
    k = hat(phi)
    return _combine([(1.0, _EYE), (sinc, k), (cosc, matmul(k, k))])


def angle(r: Sequence[Sequence[Num]]) -> torch.Tensor:
    """The rotation angle θ ∈ [0, π] of R (:func:`vanet.arms.rotations.angle`)."""
    c = mul(0.5, sub(total([r[0][0], r[1][1], r[2][2]]), 1.0))
    return torch.atan2(tensor(norm(vee(r))), tensor(c))


def log(r: Sequence[Sequence[Num]]) -> list[torch.Tensor]:
    """The rotation vector of R on |φ| <= π (:func:`vanet.arms.rotations.log`, both branches)."""
    c = torch.clamp(tensor(mul(0.5, sub(total([r[0][0], r[1][1], r[2][2]]), 1.0))), -1.0, 1.0)
    v = vee(r)
    s2 = dot(v, v)
    assert isinstance(s2, torch.Tensor)
    nonzero = s2 > 0
    s = torch.where(nonzero, torch.where(nonzero, s2, 1.0).sqrt(), 0.0)
    t = torch.atan2(s, c)
    small = s2 < SMALL**2
    ratio = torch.where(small, 1 + s2 / 6 + 7 * s2 * s2 / 360, t / torch.where(small, 1.0, s))
    regular = [ratio * x for x in v]
    # Near π: (R + Rᵀ)/2 = cos θ I + (1 - cos θ) k kᵀ; k from its largest diagonal entry.
    near_pi = t > NEAR_PI
    scale = torch.where(near_pi, 1 - c, 1.0)
    kk = [[(mul(0.5, add(r[i][j], r[j][i])) - c * _EYE[i][j]) / scale for j in range(3)]
          for i in range(3)]  # fmt: skip
    d0, d1, d2 = kk[0][0], kk[1][1], kk[2][2]
    first = (d0 >= d1) & (d0 >= d2)  # torch.argmax: the first of equal maxima
    second = ~first & (d1 >= d2)
    col = [torch.where(first, kk[j][0], torch.where(second, kk[j][1], kk[j][2])) for j in range(3)]
    kii = torch.where(first, col[0], torch.where(second, col[1], col[2]))
    root = torch.where(near_pi, kii, 1.0).clamp_min(1e-300).sqrt()
    axis = [x / root for x in col]
    flip = tensor(dot(axis, v)) < 0
    axis = [torch.where(flip, -x, x) for x in axis]
    return [torch.where(near_pi, t * k, reg) for k, reg in zip(axis, regular)]


def left_jacobian_inverse(e: Sequence[torch.Tensor]) -> Mat:
    """J_l(e)^{-1} = J_r(−e)^{-1} = I − ½[e]× + β(θ)[e]×² (:mod:`vanet.arms.rotations`)."""
    t2 = dot(e, e)
    assert isinstance(t2, torch.Tensor)
    small, t, big = _small_angle(t2)
    series = 1 / 12 + t2 / 720 + t2 * t2 / 30240
    half = t / 2
    beta = where(small, series, 1 / big - torch.cos(half) / (2 * t * torch.sin(half)))
    k = hat([-x for x in e])
    return _combine([(1.0, _EYE), (0.5, k), (beta, matmul(k, k))])
