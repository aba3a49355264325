"""Obstacles in the task space and exact signed distances to points and link segments.

Used by end-point trajectory planning (Sec. III-A: each subsystem's ETP part plans its virtual
end-point "based on the task environment"; Fig. 10) and by the clearance check of a trajectory.
Distances are signed: positive outside an obstacle, negative inside. A link is the segment between
two consecutive joint positions, so the clearance is exact along the whole link, not only at sampled
points; a link of radius r (a capsule around the segment) subtracts r.

In the plane: :class:`Circle`, :class:`Capsule`, :class:`Box`. In space (base frame, (..., 3)):
:class:`Sphere`, :class:`Capsule3D` and :class:`Box3D` (oriented by URDF roll-pitch-yaw). Meshes and
self-collision are not modelled.
"""

from __future__ import annotations

import dataclasses
import functools
import math
from collections.abc import Sequence
from typing import Literal

import torch

from vanet.arms.rotations import from_rpy
from vanet.errors import ParameterError


def _coordinates(name: str, values, n: int) -> None:
    """Refuse ``values`` unless they are ``n`` finite numbers."""
    if len(values) != n or not all(math.isfinite(v) for v in values):
        raise ParameterError(f"{name}: expected {n} finite numbers, got {list(values)}")


def _positive(name: str, value: float) -> None:
    """Refuse ``value`` unless it is finite and > 0."""
    if not (math.isfinite(value) and value > 0):
        raise ParameterError(f"{name}: must be > 0, got {value}")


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

    def __post_init__(self) -> None:
        self.check()

    def check(self) -> None:
        """Finite coordinates; a positive radius."""
        _coordinates("center", self.center, 2)
        _positive("radius", self.radius)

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

    def __post_init__(self) -> None:
        self.check()

    def check(self) -> None:
        """Finite coordinates; a positive radius."""
        _coordinates("a", self.a, 2)
        _coordinates("b", self.b, 2)
        _positive("radius", self.radius)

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

    def __post_init__(self) -> None:
        self.check()

    def check(self) -> None:
        """Finite coordinates; positive half extents."""
        _coordinates("center", self.center, 2)
        _coordinates("half_extents", self.half_extents, 2)
        if not min(self.half_extents) > 0:
            raise ParameterError(f"half_extents: must be > 0, got {list(self.half_extents)}")
        _coordinates("angle", (self.angle,), 1)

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

    def segment_distance(self, a: torch.Tensor, b: torch.Tensor) -> torch.Tensor:
        """Signed distance of segments a-b (..., 2) -> (...) [m].

        The box SDF is convex, so its minimum along the segment is found by ternary search
        (80 steps of 2/3 leave an interval of (2/3)^80 ~ 1e-14 of the segment).
        """
        return _convex_minimum(self.point_distance, a, b)


def _segments_distance(p1, q1, p2, q2) -> torch.Tensor:
    """Distance between segments p1-q1 and p2-q2 in any dimension, (..., d) -> (...).

    The closest points of the two segments in closed form (Ericson, Real-Time Collision Detection,
    sec. 5.1.9): minimise over s for the unconstrained t, clamp, and re-solve for the other
    parameter where the clamp binds; parallel and degenerate (point) segments included.
    """
    d1, d2, r = q1 - p1, q2 - p2, p1 - p2
    a, e = (d1 * d1).sum(-1), (d2 * d2).sum(-1)
    b, c, f = (d1 * d2).sum(-1), (d1 * r).sum(-1), (d2 * r).sum(-1)
    tiny = 1e-300
    a_ok, e_ok = a > tiny, e > tiny
    a_s, e_s = torch.where(a_ok, a, 1.0), torch.where(e_ok, e, 1.0)
    denom = a * e - b * b
    d_ok = denom > 1e-14 * a * e  # not parallel
    s = torch.where(d_ok, (b * f - c * e) / torch.where(d_ok, denom, 1.0), 0.0).clamp(0, 1)
    t = (b * s + f) / e_s
    s = torch.where(
        t < 0, (-c / a_s).clamp(0, 1), torch.where(t > 1, ((b - c) / a_s).clamp(0, 1), s)
    )
    t = t.clamp(0, 1)
    # a point for a segment: the other's closest point alone
    s = torch.where(a_ok, torch.where(e_ok, s, (-c / a_s).clamp(0, 1)), 0.0)
    t = torch.where(e_ok, torch.where(a_ok, t, (f / e_s).clamp(0, 1)), 0.0)
    return (p1 + s[..., None] * d1 - p2 - t[..., None] * d2).norm(dim=-1)


def _convex_minimum(f, a: torch.Tensor, b: torch.Tensor, iters: int = 80) -> torch.Tensor:
    """The minimum of a convex function f of points over the segment a-b, by ternary search: (...)."""
    lo = torch.zeros(a.shape[:-1], dtype=a.dtype, device=a.device)
    hi = torch.ones_like(lo)
    for _ in range(iters):
        m1, m2 = lo + (hi - lo) / 3, hi - (hi - lo) / 3
        left = f(a + m1[..., None] * (b - a)) <= f(a + m2[..., None] * (b - a))
        hi = torch.where(left, m2, hi)
        lo = torch.where(left, lo, m1)
    return f(a + ((lo + hi) / 2)[..., None] * (b - a))


def _vector(values, like: torch.Tensor) -> torch.Tensor:
    return torch.tensor(values, dtype=like.dtype, device=like.device)


@dataclasses.dataclass(frozen=True)
class Sphere:
    """A ball of ``radius`` [m] around ``center`` [m], in the base frame."""

    center: tuple[float, float, float]
    radius: float
    type: Literal["sphere"] = "sphere"

    def __post_init__(self) -> None:
        self.check()

    def check(self) -> None:
        """Finite coordinates; a positive radius."""
        _coordinates("center", self.center, 3)
        _positive("radius", self.radius)

    def point_distance(self, x: torch.Tensor) -> torch.Tensor:
        """Signed distance of points ``x`` (..., 3) -> (...) [m]."""
        return (x - _vector(self.center, x)).norm(dim=-1) - self.radius

    def segment_distance(self, a: torch.Tensor, b: torch.Tensor) -> torch.Tensor:
        """Signed distance of segments a-b (..., 3) -> (...) [m]: exact along the segment."""
        c = _vector(self.center, a).expand_as(a)
        return (c - _closest_on_segment(c, a, b)).norm(dim=-1) - self.radius


@dataclasses.dataclass(frozen=True)
class Capsule3D:
    """All points within ``radius`` [m] of the segment ``a``-``b`` [m] (a pole, a rail, a bar)."""

    a: tuple[float, float, float]
    b: tuple[float, float, float]
    radius: float
    type: Literal["capsule3d"] = "capsule3d"

    def __post_init__(self) -> None:
        self.check()

    def check(self) -> None:
        """Finite coordinates; a positive radius."""
        _coordinates("a", self.a, 3)
        _coordinates("b", self.b, 3)
        _positive("radius", self.radius)

    def _ends(self, like: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        return _vector(self.a, like).expand_as(like), _vector(self.b, like).expand_as(like)

    def point_distance(self, x: torch.Tensor) -> torch.Tensor:
        """Signed distance of points ``x`` (..., 3) -> (...) [m]."""
        a, b = self._ends(x)
        return (x - _closest_on_segment(x, a, b)).norm(dim=-1) - self.radius

    def segment_distance(self, p: torch.Tensor, q: torch.Tensor) -> torch.Tensor:
        """Signed distance of segments p-q (..., 3) -> (...) [m]: closest points in closed form."""
        a, b = self._ends(p)
        return _segments_distance(p, q, a, b) - self.radius


@dataclasses.dataclass(frozen=True)
class Box3D:
    """A cuboid: ``center`` [m], ``half_extents`` [m] along its axes, turned by ``rpy`` [rad].

    The box's axes are the columns of Rz(yaw) Ry(pitch) Rx(roll) (the URDF convention).
    """

    center: tuple[float, float, float]
    half_extents: tuple[float, float, float]
    rpy: tuple[float, float, float] = (0.0, 0.0, 0.0)
    type: Literal["box3d"] = "box3d"

    def __post_init__(self) -> None:
        self.check()

    def check(self) -> None:
        """Finite coordinates; positive half extents."""
        _coordinates("center", self.center, 3)
        _coordinates("half_extents", self.half_extents, 3)
        if not min(self.half_extents) > 0:
            raise ParameterError(f"half_extents: must be > 0, got {list(self.half_extents)}")
        _coordinates("rpy", self.rpy, 3)

    @functools.cached_property
    def rotation(self) -> torch.Tensor:
        """The box's axes as the columns of a (3, 3) float64 rotation matrix."""
        return from_rpy(self.rpy)

    def _sdf(self, like: torch.Tensor):
        rot = self.rotation.to(like)
        center, half = _vector(self.center, like), _vector(self.half_extents, like)

        def sdf(x: torch.Tensor) -> torch.Tensor:
            q = ((x - center) @ rot).abs() - half  # Rᵀ (x - c) as row vectors, folded
            return q.clamp_min(0).norm(dim=-1) + q.amax(-1).clamp_max(0)

        return sdf

    def point_distance(self, x: torch.Tensor) -> torch.Tensor:
        """Signed distance of points ``x`` (..., 3) -> (...) [m] (exact box SDF)."""
        return self._sdf(x)(x)

    def segment_distance(self, a: torch.Tensor, b: torch.Tensor) -> torch.Tensor:
        """Signed distance of segments a-b (..., 3) -> (...) [m].

        The box SDF is convex, so its minimum along the segment is found by ternary search (80
        steps of 2/3 leave (2/3)^80 ~ 1e-14 of the segment; the SDF is 1-Lipschitz).
        """
        return _convex_minimum(self._sdf(a), a, b)


Obstacle = Circle | Capsule | Box
Obstacle3D = Sphere | Capsule3D | Box3D


def link_distances(
    joints: torch.Tensor, obstacles: Sequence, radii: float | torch.Tensor = 0.0
) -> torch.Tensor:
    """Signed distance of every link to every obstacle.

    Args:
        joints: (..., m + 1, p) base (or first joint), joint and end-effector positions [m], p = 2
            with planar obstacles, 3 with spatial ones.
        obstacles: The obstacles (O of them).
        radii: The links' radii [m] (scalar or (m,)): each link is the capsule of that radius
            around the segment between its joints (0: the segment itself).

    Returns:
        (..., m, O) signed distances [m]; negative where a link enters an obstacle.
    """
    a, b = joints[..., :-1, :], joints[..., 1:, :]
    if not obstacles:
        return a.new_full((*a.shape[:-1], 0), math.inf)
    r = torch.as_tensor(radii, dtype=joints.dtype, device=joints.device)
    if r.ndim == 1 and r.shape[0] != a.shape[-2]:
        raise ParameterError(f"radii: expected 1 or {a.shape[-2]} values, got {r.shape[0]}")
    if not bool((r >= 0).all()) or not bool(torch.isfinite(r).all()):
        raise ParameterError(f"radii: must be finite and >= 0, got {r.tolist()}")
    d = torch.stack([o.segment_distance(a, b) for o in obstacles], dim=-1)
    return d - (r[..., None] if r.ndim == 1 else r)


def clearance(
    joints: torch.Tensor, obstacles: Sequence, radii: float | torch.Tensor = 0.0
) -> torch.Tensor:
    """The arm's clearance: the smallest signed link-obstacle distance, (..., m + 1, p) -> (...) [m].

    ``+inf`` when there are no obstacles; ``radii`` as :func:`link_distances`.
    """
    d = link_distances(joints, obstacles, radii)
    if d.shape[-1] == 0:
        return joints.new_full(joints.shape[:-2], math.inf)
    return d.flatten(-2).amin(-1)
