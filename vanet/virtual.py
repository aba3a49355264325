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

from vanet.errors import ArmError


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
            raise ArmError(f"virtual point link must be an integer >= 1, got {self.link!r}")
        if not 0.0 < float(self.at) <= 1.0:
            raise ArmError(f"virtual point 'at' must be in (0, 1], got {self.at!r}")

    @classmethod
    def joint(cls, j: int) -> VirtualPoint:
        """The position of joint ``j`` (2 .. m), i.e. the end of link ``j - 1``."""
        if j < 2:
            raise ArmError(f"joint {j} is fixed at the base and cannot be a virtual end-point")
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
        """l, the dimension of a point's task coordinates."""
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


class CaseReport(NamedTuple):
    """Result of :meth:`VirtualArmSet.analyse`.

    Attributes:
        case: Which case of Fig. 2 applies.
        rank: Numerical rank of the concatenated Jacobian J_v at the posture.
        rows: l * n, the number of task coordinates of the concatenated map (2).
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
    """

    arm: KinematicModel
    points: tuple[VirtualPoint, ...]

    def __post_init__(self) -> None:
        if len(self.points) == 0:
            raise ArmError("a virtual-arm set needs at least one point")
        m = self.arm.n_joints
        for p in self.points:
            if p.link > m:
                raise ArmError(f"virtual point on link {p.link} is outside the {m}-link chain")

    @property
    def n(self) -> int:
        """Number of virtual arms (subsystems)."""
        return len(self.points)

    def forward(self, theta: torch.Tensor) -> torch.Tensor:
        """Eq. (2): every virtual end-point. ``(B, m) -> (B, n, l)``."""
        return self.arm.points(theta, self.points)

    def jacobians(self, theta: torch.Tensor) -> torch.Tensor:
        """Per-arm Jacobians J_v^k = dX_v^k/dθ. ``(B, m) -> (B, n, l, m)``."""
        return self.arm.jacobian(theta, self.points)

    def concatenated_jacobian(self, theta: torch.Tensor) -> torch.Tensor:
        """J_v of (13): the per-arm Jacobians stacked. ``(B, m) -> (B, l n, m)``."""
        j = self.jacobians(theta)
        return j.reshape(j.shape[0], -1, j.shape[-1])

    def structural_gaps(self, l: int) -> list[tuple[str, str, int]]:
        """Pairs of consecutive controlled points (base first) with fewer than ``l`` joints between.

        A point on link k is moved by joints 1..k, so between a point on link a and a point on link
        b > a lie joints a+1..b. With fewer than l of them, the outer point cannot be placed
        independently of the inner one (Fig. 2(c)); the base counts as a point on "link 0".
        """
        m = self.arm.n_joints
        ordered = sorted(set(self.points), key=lambda p: (p.link, p.at))
        gaps = []
        prev_link, prev_name = 0, "base"
        for p in ordered:
            between = p.link - prev_link
            if between < l:
                gaps.append((prev_name, p.label(m), between))
            prev_link, prev_name = p.link, p.label(m)
        if len(ordered) < len(self.points):
            gaps.append(("a point", "itself (listed twice)", 0))
        return gaps

    def analyse(self, theta: torch.Tensor, rtol: float = 1e-9) -> CaseReport:
        """Which case of Fig. 2 the inverse problem of (2) is at posture ``theta``, and why.

        Args:
            theta: (m,) or (1, m) joint vector [rad].
            rtol: Singular values below ``rtol * max(l n, m) * s_max`` count as zero.

        Returns:
            A :class:`CaseReport`. Over-constrained when l n > m (more task coordinates than joints,
            Fig. 2(b)); singular when two controlled points have fewer than l joints between them
            (Fig. 2(c)) or J_v loses rank at this posture; otherwise redundant (l n < m) or
            determined (l n = m).
        """
        theta = theta.reshape(1, -1)
        jv = self.concatenated_jacobian(theta)[0]
        rows, m = jv.shape
        l = rows // self.n
        s = torch.linalg.svdvals(jv.double())
        tol = rtol * max(rows, m) * float(s.max()) if s.numel() else 0.0
        rank = int((s > tol).sum())
        if rows > m:
            reason = (
                f"{self.n} virtual arms x {l} task coordinates = {rows} > {m} joints: no posture "
                f"satisfies (2) in general; the equilibrium is the least-squares point (19)"
            )
            return CaseReport(Case.OVER_CONSTRAINED, rank, rows, m, reason)
        gaps = self.structural_gaps(l)
        if gaps:
            a, b, k = gaps[0]
            reason = (
                f"only {k} joint(s) between {a} and {b}, fewer than the {l} task coordinates: both "
                f"cannot be placed at once (rank of J_v is {rank} < {rows})"
            )
            return CaseReport(Case.SINGULAR, rank, rows, m, reason)
        if rank < rows:
            reason = f"J_v loses rank at this posture ({rank} < {rows}): a kinematic singularity"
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
