"""Arithmetic on entries that are (B,) tensors or Python numbers, folding the numbers.

A kernel is generated from a structure whose constants are Python floats (a URDF's joint
frames are mostly zeros and ones): multiplying by 0 drops a term and by 1 keeps the other factor,
so the traced graph holds only the operations the structure needs. Vectors are lists of entries
(3 for positions and axes, 6 for spatial vectors), matrices lists of rows.
"""

from __future__ import annotations

from collections.abc import Sequence

import torch

Entry = torch.Tensor | float
Vector = list[Entry]
#: What the functions read: any sequence of entries (a list of numbers too).
Entries = Sequence[Entry]
Rows = Sequence[Sequence[Entry]]


def add(*terms: Entry) -> Entry:
    """Σ terms, zeros dropped (the numbers summed first)."""
    number = 0.0
    tensors = []
    for x in terms:
        if isinstance(x, torch.Tensor):
            tensors.append(x)
        else:
            number += x
    if not tensors:
        return number
    total = tensors[0]
    for x in tensors[1:]:
        total = total + x
    return total + number if number != 0.0 else total


def sub(a: Entry, b: Entry) -> Entry:
    """The difference a − b."""
    return add(a, neg(b))


def neg(a: Entry) -> Entry:
    """−a."""
    return -a if isinstance(a, torch.Tensor) else -float(a)


def mul(a: Entry, b: Entry) -> Entry:
    """The product a b, folding 0 and ±1."""
    if not isinstance(a, torch.Tensor) and not isinstance(b, torch.Tensor):
        return float(a) * float(b)
    if not isinstance(a, torch.Tensor):
        a, b = b, a
    if isinstance(b, torch.Tensor):
        return a * b
    if b == 0.0:
        return 0.0
    if b == 1.0:
        return a
    if b == -1.0:
        return -a
    return a * b


def dot(u: Entries, v: Entries) -> Entry:
    """The dot product u · v."""
    return add(*(mul(a, b) for a, b in zip(u, v)))


def cross(u: Entries, v: Entries) -> Vector:
    """The cross product u × v of 3-vectors."""
    return [
        sub(mul(u[1], v[2]), mul(u[2], v[1])),
        sub(mul(u[2], v[0]), mul(u[0], v[2])),
        sub(mul(u[0], v[1]), mul(u[1], v[0])),
    ]


def vadd(*vs: Entries) -> Vector:
    """Σ vs, entry by entry."""
    return [add(*xs) for xs in zip(*vs)]


def vsub(u: Entries, v: Entries) -> Vector:
    """The difference u − v."""
    return [sub(a, b) for a, b in zip(u, v)]


def scale(a: Entry, v: Entries) -> Vector:
    """The multiple a v."""
    return [mul(a, x) for x in v]


def matvec(a: Rows, v: Entries) -> Vector:
    """A v."""
    return [dot(row, v) for row in a]


def matmul(a: Rows, b: Rows) -> list[Vector]:
    """A B."""
    cols = list(zip(*b))
    return [[dot(row, list(col)) for col in cols] for row in a]


def transpose(a: Rows) -> list[Vector]:
    """Aᵀ."""
    return [list(col) for col in zip(*a)]


def tensor(x: Entry, like: torch.Tensor) -> torch.Tensor:
    """``x`` as a (B,) tensor shaped like ``like`` (a number is broadcast)."""
    return x if isinstance(x, torch.Tensor) else torch.full_like(like, float(x))


__all__ = [
    "Entries",
    "Entry",
    "Rows",
    "Vector",
    "add",
    "cross",
    "dot",
    "matmul",
    "matvec",
    "mul",
    "neg",
    "scale",
    "sub",
    "tensor",
    "transpose",
    "vadd",
    "vsub",
]
