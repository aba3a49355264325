"""Virtual arms: virtual end-points on the chain, and sets of them (Sec. II, eqs. (1)-(2), Fig. 2).

A virtual arm has the same kinematic structure as the actual arm except that its end-point lies on an
intermediate joint or link point. Links are numbered from 1 as in the paper; ``VirtualPoint(link=k,
at=a)`` is the point at fraction ``a`` along link ``k``. Joint ``j`` (j >= 2) is the end of link
``j - 1``; the actual end-effector is the end of the last link.
"""

from __future__ import annotations

from dataclasses import dataclass
from enum import Enum
from typing import NamedTuple, Protocol

import torch

from vanet.errors import ArmArgumentError


@dataclass(frozen=True)
class VirtualPoint:
    """A point at fraction ``at`` in (0, 1] along link ``link`` (1-based) of the chain.

    Args:
        link: Link number, 1 .. m.
        at: Fraction of the link's length from its proximal joint, in (0, 1]; 1.0 is the distal joint.
    """

    link: int
    at: float = 1.0

    def __post_init__(self) -> None:
        if not isinstance(self.link, int) or isinstance(self.link, bool) or self.link < 1:
            reason = f"must be an integer >= 1, got {self.link!r}"
            raise ArmArgumentError(f"virtual point link {reason}", "link", reason)
        if not 0.0 < float(self.at) <= 1.0:
            reason = f"must be in (0, 1], got {self.at!r}"
            raise ArmArgumentError(f"virtual point 'at' {reason}", "at", reason)

    @classmethod
    def joint(cls, j: int) -> VirtualPoint:
        """The position of joint ``j`` (2 .. m), i.e. the end of link ``j - 1``."""
        if j < 2:
            reason = f"joint {j} is fixed at the base and cannot be a virtual end-point"
            raise ArmArgumentError(reason, "j", reason)
        return cls(link=j - 1, at=1.0)

    @classmethod
    def midpoint(cls, link: int) -> VirtualPoint:
        """The middle of link ``link``."""
        return cls(link=link, at=0.5)

    def label(self, n_links: int) -> str:
        """A short human-readable name: ``end-effector``, ``joint 3`` or ``link 2 @ 0.50``."""
        if self.at == 1.0 and self.link == n_links:
            return "end-effector"
        if self.at == 1.0:
            return f"joint {self.link + 1}"
        return f"link {self.link} @ {self.at:.2f}"


class KinematicModel(Protocol):
    """What a virtual-arm set needs from an arm: points of the chain and their Jacobians."""

    @property
    def n_joints(self) -> int:
        """m, the number of joints."""
        ...

    @property
    def task_dim(self) -> int:
        """l, the task coordinates of a point."""
        ...

    @property
    def frame_dim(self) -> int:
        """Degrees of freedom of a rigid frame in the task space: 3 in the plane, 6 in space."""
        ...

    def limits(self, like: torch.Tensor | None = None) -> torch.Tensor:
        """Joint limits [rad], (m, 2)."""
        ...

    def points(self, theta: torch.Tensor, points: tuple[VirtualPoint, ...]) -> torch.Tensor:
        """Task coordinates of the points: ``(B, m) -> (B, n, l)``."""
        ...

    def jacobian(self, theta: torch.Tensor, points: tuple[VirtualPoint, ...]) -> torch.Tensor:
        """Jacobians of the points: ``(B, m) -> (B, n, l, m)``."""
        ...


class Case(str, Enum):
    """The three cases of Fig. 2 (plus the exactly determined one)."""

    REDUNDANT = "redundant"
    DETERMINED = "determined"
    OVER_CONSTRAINED = "over-constrained"
    SINGULAR = "singular"


#: :attr:`Gap.outer` of a point listed twice with shared coordinates.
TWICE = "itself (listed twice)"


class Gap(NamedTuple):
    """Two consecutive controlled points of which the outer cannot be placed independently.

    Attributes:
        inner: The inner point's label (``base`` for the manipulator base).
        outer: The outer point's label.
        joints: Joints between them (a point on link k is moved by joints 1..k).
        free: Degrees of freedom the outer point has once the inner points are placed.
        needed: The outer point's controlled task coordinates, more than ``free``.
    """

    inner: str
    outer: str
    joints: int
    free: int
    needed: int


class CaseReport(NamedTuple):
    """Result of :meth:`VirtualArmSet.analyse`.

    Attributes:
        case: Which case of Fig. 2 applies.
        rank: Numerical rank of the concatenated Jacobian J_v at the posture.
        rows: Σ_k l_k, the number of controlled task coordinates of the concatenated map (2)
            (l n when every point controls all its l coordinates).
        joints: m, the number of joints.
        reason: The explanation, in words.
    """

    case: Case
    rank: int
    rows: int
    joints: int
    reason: str


@dataclass(frozen=True)
class VirtualArmSet:
    """A set of n virtual arms on one actual arm: the concatenated map (2) and Jacobian J_v.

    Args:
        arm: The kinematic model (``PlanarArm`` or ``ChainArm``).
        points: The n virtual end-points, in subsystem order.
        coordinates: Which of its l task coordinates each point controls: one mask of l booleans
            per point (e.g. position only, of a pose arm's (x, y, z, φ)); None: all of them.
            A coordinate of zero weight in W^k (7) is not controlled (:meth:`from_weights`).
    """

    arm: KinematicModel
    points: tuple[VirtualPoint, ...]
    coordinates: tuple[tuple[bool, ...], ...] | None = None

    def __post_init__(self) -> None:
        if len(self.points) == 0:
            reason = "a virtual-arm set needs at least one point"
            raise ArmArgumentError(reason, "points", reason)
        m = self.arm.n_joints
        for p in self.points:
            if p.link > m:
                reason = f"virtual point on link {p.link} is outside the {m}-link chain"
                raise ArmArgumentError(reason, "points", reason)
        if self.coordinates is not None:
            masks = tuple(tuple(bool(c) for c in mask) for mask in self.coordinates)
            l = self.arm.task_dim
            if len(masks) != len(self.points) or any(len(mask) != l for mask in masks):
                reason = f"expected {len(self.points)} masks of {l} task coordinates"
                raise ArmArgumentError(f"coordinates: {reason}", "coordinates", reason)
            if not any(any(mask) for mask in masks):
                reason = "no point controls any task coordinate"
                raise ArmArgumentError(f"coordinates: {reason}", "coordinates", reason)
            object.__setattr__(self, "coordinates", masks)

    @classmethod
    def from_weights(cls, arm: KinematicModel, points, weights) -> VirtualArmSet:
        """The set whose points control the coordinates of positive weight: ``weights`` (n, l)."""
        w = torch.as_tensor(weights, dtype=torch.float64).expand(len(points), arm.task_dim)
        return cls(arm, tuple(points), tuple(tuple(bool(v > 0) for v in row) for row in w))

    @property
    def n(self) -> int:
        """Number of virtual arms (subsystems)."""
        return len(self.points)

    @property
    def masks(self) -> tuple[tuple[bool, ...], ...]:
        """The controlled coordinates of every point, (n, l) booleans."""
        if self.coordinates is None:
            return ((True,) * self.arm.task_dim,) * self.n
        return self.coordinates

    def forward(self, theta: torch.Tensor) -> torch.Tensor:
        """Eq. (2): every virtual end-point. ``(B, m) -> (B, n, l)``."""
        return self.arm.points(theta, self.points)

    def jacobians(self, theta: torch.Tensor) -> torch.Tensor:
        """Per-arm Jacobians J_v^k = dX_v^k/dθ. ``(B, m) -> (B, n, l, m)``."""
        return self.arm.jacobian(theta, self.points)

    def concatenated_jacobian(self, theta: torch.Tensor) -> torch.Tensor:
        """J_v of (13): the per-arm Jacobians' controlled rows stacked. ``(B, m) -> (B, rows, m)``."""
        j = self.jacobians(theta)
        j = j.reshape(j.shape[0], -1, j.shape[-1])
        if self.coordinates is None:
            return j
        keep = torch.tensor(self.masks, device=j.device).reshape(-1)
        return j[:, keep]

    def structural_gaps(self) -> list[Gap]:
        """Consecutive controlled points (base first) of which the outer cannot be placed freely.

        A point on link k is moved by joints 1..k. Walking out from the base (a fixed frame), the
        frame of the next point's link has g = min(d, f + j) degrees of freedom left, with j the
        joints since the previous point, f what the previous point left of its own frame and d
        the dof of a frame (3 in the plane, 6 in space); a point controlling l_k coordinates
        needs l_k <= g and leaves f = g - l_k. With l_k = d for every point this is the rule of
        Fig. 2(c): fewer than l joints between two points. A gap means that J_v loses rank at
        every posture. Points listed twice merge their coordinates (one controlling the position,
        another the orientation); a coordinate controlled twice is a gap.
        """
        m = self.arm.n_joints
        merged: dict[VirtualPoint, list[bool]] = {}
        gaps = []
        for p, mask in zip(self.points, self.masks):
            if p in merged and any(a and b for a, b in zip(merged[p], mask)):
                gaps.append(Gap(p.label(m), TWICE, 0, 0, sum(mask)))
            merged[p] = [a or b for a, b in zip(merged.get(p, mask), mask)]
        d = self.arm.frame_dim
        free, prev_link, prev_name = 0, 0, "base"
        for p in sorted(merged, key=lambda q: (q.link, q.at)):
            needed = sum(merged[p])
            if needed == 0:
                continue
            joints = p.link - prev_link
            dof = min(d, free + joints)
            if needed > dof:
                gaps.append(Gap(prev_name, p.label(m), joints, dof, needed))
            free = max(dof - needed, 0)
            prev_link, prev_name = p.link, p.label(m)
        return gaps

    def _rank(self, theta: torch.Tensor, rtol: float) -> torch.Tensor:
        """Numerical rank of J_v at each posture (B, m) -> (B,)."""
        jv = self.concatenated_jacobian(theta).double()
        s = torch.linalg.svdvals(jv)
        rows, m = jv.shape[-2:]
        tol = rtol * max(rows, m) * s.amax(-1, keepdim=True)
        return (s > tol).sum(-1)

    def analyse(self, theta: torch.Tensor, rtol: float = 1e-9, samples: int = 8) -> CaseReport:
        """Which case of Fig. 2 the inverse problem of (2) is at posture ``theta``, and why.

        Args:
            theta: (m,) or (1, m) joint vector [rad].
            rtol: Singular values below ``rtol * max(rows, m) * s_max`` count as zero.
            samples: Where J_v loses rank at ``theta``, the number of random postures within the
                limits (seeded) at which the rank is checked too, to tell the arm's geometry from
                a singular posture.

        Returns:
            A :class:`CaseReport`, counting each point's controlled coordinates (``rows`` = Σ l_k).
            Over-constrained when rows > m (more task coordinates than joints, Fig. 2(b));
            singular when a point cannot be placed independently of the inner ones
            (:meth:`structural_gaps`, Fig. 2(c)) or J_v loses rank at this posture; otherwise
            redundant (rows < m) or determined (rows = m).
        """
        theta = theta.reshape(1, -1)
        m = self.arm.n_joints
        rows = sum(sum(mask) for mask in self.masks)
        rank = int(self._rank(theta, rtol)[0])
        counts = [sum(mask) for mask in self.masks]
        if len(set(counts)) == 1:
            what = f"{self.n} virtual arms x {counts[0]}"
        else:
            what = f"{self.n} virtual arms with {' + '.join(map(str, counts))}"
        if rows > m:
            reason = (
                f"{what} task coordinates = {rows} > {m} joints: no posture "
                f"satisfies (2) in general; the equilibrium is the least-squares point (19)"
            )
            return CaseReport(Case.OVER_CONSTRAINED, rank, rows, m, reason)
        gaps = self.structural_gaps()
        if gaps:
            g = gaps[0]
            left = "" if g.free == min(g.joints, self.arm.frame_dim) else f" ({g.free} dof left)"
            if g.outer == TWICE:
                reason = f"{g.inner} is listed twice with shared task coordinates"
            else:
                reason = (
                    f"only {g.joints} joint(s) between {g.inner} and {g.outer}{left}, fewer than "
                    f"its {g.needed} task coordinates: both cannot be placed at once"
                )
            reason += f" (rank of J_v is {rank} < {rows})"
            return CaseReport(Case.SINGULAR, rank, rows, m, reason)
        if rank < rows:
            reason = f"J_v loses rank at this posture ({rank} < {rows}): a kinematic singularity"
            if samples > 0:
                gen = torch.Generator().manual_seed(0)
                limits = self.arm.limits(theta)
                u = torch.rand(samples, m, generator=gen, dtype=theta.dtype).to(theta.device)
                others = limits[:, 0] + u * (limits[:, 1] - limits[:, 0])
                if bool((self._rank(others, rtol) < rows).all()):
                    reason = (
                        f"J_v has rank {rank} < {rows} here and at {samples} random postures "
                        "within the limits: the arm's geometry ties these coordinates (e.g. a "
                        "point on the axes of the joints beyond it), not a singular posture"
                    )
            return CaseReport(Case.SINGULAR, rank, rows, m, reason)
        if rows < m:
            reason = (
                f"{rows} task coordinates < {m} joints and J_v has full rank {rank}: "
                f"{m - rows} redundant degree(s) of freedom remain"
            )
            return CaseReport(Case.REDUNDANT, rank, rows, m, reason)
        reason = (
            f"{rows} task coordinates = {m} joints and J_v has full rank: a unique local solution"
        )
        return CaseReport(Case.DETERMINED, rank, rows, m, reason)
