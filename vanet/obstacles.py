"""Obstacles in the planar task space and exact signed distances to points and link segments.

Used by end-point trajectory planning (Sec. III-A: each subsystem's ETP part plans its virtual
end-point "based on the task environment"; Fig. 10) and by the clearance check of a trajectory.
Distances are signed: positive outside an obstacle, negative inside. A link is the segment between
two consecutive joint positions, so the clearance is exact along the whole link, not only at sampled
points.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Sequence
from typing import Literal

import torch


def _closest_on_segment(x: torch.Tensor, a: torch.Tensor, b: torch.Tensor) -> torch.Tensor:
    """Closest point to ``x`` on segment ``a``-``b``; all (..., 2)."""
    ab = b - a
    t = ((x - a) * ab).sum(-1) / (ab * ab).sum(-1).clamp_min(1e-300)
    return a + t.clamp(0.0, 1.0)[..., None] * ab


def _segment_segment(a, b, c, d) -> torch.Tensor:
    """Distance between segments a-b and c-d (..., 2) -> (...); zero if they cross."""

    def cross(u, v):
        return u[..., 0] * v[..., 1] - u[..., 1] * v[..., 0]

    r, s = b - a, d - c
    denom = cross(r, s)
    qp = c - a
    safe = torch.where(denom.abs() > 1e-300, denom, torch.ones_like(denom))
    t, u = cross(qp, s) / safe, cross(qp, r) / safe
    crossing = (denom.abs() > 1e-300) & (t >= 0) & (t <= 1) & (u >= 0) & (u <= 1)
    ends = torch.stack(
        [
            (a - _closest_on_segment(a, c, d)).norm(dim=-1),
            (b - _closest_on_segment(b, c, d)).norm(dim=-1),
            (c - _closest_on_segment(c, a, b)).norm(dim=-1),
            (d - _closest_on_segment(d, a, b)).norm(dim=-1),
        ]
    ).amin(0)
    return torch.where(crossing, torch.zeros_like(ends), ends)


@dataclasses.dataclass(frozen=True)
class Circle:
    """A disc of ``radius`` [m] around ``center`` [m] (the obstacles of Fig. 10)."""

    center: tuple[float, float]
    radius: float
    type: Literal["circle"] = "circle"

    def check(self) -> None:
        """A positive radius."""
        if not self.radius > 0:
            raise ValueError(f"radius: must be > 0, got {self.radius}")

    def _c(self, like: torch.Tensor) -> torch.Tensor:
        return torch.tensor(self.center, dtype=like.dtype, device=like.device)

    def point_distance(self, x: torch.Tensor) -> torch.Tensor:
        """Signed distance of points ``x`` (..., 2) -> (...) [m]."""
        return (x - self._c(x)).norm(dim=-1) - self.radius

    def segment_distance(self, a: torch.Tensor, b: torch.Tensor) -> torch.Tensor:
        """Signed distance of segments a-b (..., 2) -> (...) [m]: exact along the segment."""
        c = self._c(a)
        return (c - _closest_on_segment(c.expand_as(a), a, b)).norm(dim=-1) - self.radius


@dataclasses.dataclass(frozen=True)
class Capsule:
    """All points within ``radius`` [m] of the segment ``a``-``b`` [m] (a wall, a pole seen in plan)."""

    a: tuple[float, float]
    b: tuple[float, float]
    radius: float
    type: Literal["capsule"] = "capsule"

    def check(self) -> None:
        """A positive radius."""
        if not self.radius > 0:
            raise ValueError(f"radius: must be > 0, got {self.radius}")

    def _ends(self, like: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        a = torch.tensor(self.a, dtype=like.dtype, device=like.device)
        b = torch.tensor(self.b, dtype=like.dtype, device=like.device)
        return a.expand_as(like), b.expand_as(like)

    def point_distance(self, x: torch.Tensor) -> torch.Tensor:
        """Signed distance of points ``x`` (..., 2) -> (...) [m]."""
        a, b = self._ends(x)
        return (x - _closest_on_segment(x, a, b)).norm(dim=-1) - self.radius

    def segment_distance(self, p: torch.Tensor, q: torch.Tensor) -> torch.Tensor:
        """Signed distance of segments p-q (..., 2) -> (...) [m]."""
        a, b = self._ends(p)
        return _segment_segment(p, q, a, b) - self.radius


@dataclasses.dataclass(frozen=True)
class Box:
    """A rectangle: ``center`` [m], ``half_extents`` [m] along its axes, rotated by ``angle`` [rad]."""

    center: tuple[float, float]
    half_extents: tuple[float, float]
    angle: float = 0.0
    type: Literal["box"] = "box"

    def check(self) -> None:
        """Positive half extents."""
        if not min(self.half_extents) > 0:
            raise ValueError(f"half_extents: must be > 0, got {list(self.half_extents)}")

    def _local(self, x: torch.Tensor) -> torch.Tensor:
        c = torch.tensor(self.center, dtype=x.dtype, device=x.device)
        co, si = math.cos(self.angle), math.sin(self.angle)
        d = x - c
        return torch.stack((co * d[..., 0] + si * d[..., 1], -si * d[..., 0] + co * d[..., 1]), -1)

    def point_distance(self, x: torch.Tensor) -> torch.Tensor:
        """Signed distance of points ``x`` (..., 2) -> (...) [m] (exact box SDF)."""
        h = torch.tensor(self.half_extents, dtype=x.dtype, device=x.device)
        q = self._local(x).abs() - h
        outside = q.clamp_min(0).norm(dim=-1)
        inside = q.amax(-1).clamp_max(0)
        return outside + inside

    def segment_distance(self, a: torch.Tensor, b: torch.Tensor, iters: int = 80) -> torch.Tensor:
        """Signed distance of segments a-b (..., 2) -> (...) [m].

        The box SDF is convex, so its minimum along the segment is found by ternary search
        (``iters`` halvings of 2/3 leave an interval of (2/3)^80 ~ 1e-14 of the segment).
        """
        lo = torch.zeros(a.shape[:-1], dtype=a.dtype, device=a.device)
        hi = torch.ones_like(lo)

        def f(t):
            return self.point_distance(a + t[..., None] * (b - a))

        for _ in range(iters):
            m1, m2 = lo + (hi - lo) / 3, hi - (hi - lo) / 3
            left = f(m1) <= f(m2)
            hi = torch.where(left, m2, hi)
            lo = torch.where(left, lo, m1)
        return f((lo + hi) / 2)


Obstacle = Circle | Capsule | Box


def link_distances(joints: torch.Tensor, obstacles: Sequence[Obstacle]) -> torch.Tensor:
    """Signed distance of every link to every obstacle.

    Args:
        joints: (..., m + 1, 2) base, joint and end-effector positions [m].
        obstacles: The obstacles (O of them).

    Returns:
        (..., m, O) signed distances [m]; negative where a link enters an obstacle.
    """
    a, b = joints[..., :-1, :], joints[..., 1:, :]
    if not obstacles:
        return a.new_full((*a.shape[:-1], 0), math.inf)
    return torch.stack([o.segment_distance(a, b) for o in obstacles], dim=-1)


def clearance(joints: torch.Tensor, obstacles: Sequence[Obstacle]) -> torch.Tensor:
    """The arm's clearance: the smallest signed link-obstacle distance, (..., m + 1, 2) -> (...) [m].

    ``+inf`` when there are no obstacles.
    """
    d = link_distances(joints, obstacles)
    if d.shape[-1] == 0:
        return joints.new_full(joints.shape[:-2], math.inf)
    return d.flatten(-2).amin(-1)
