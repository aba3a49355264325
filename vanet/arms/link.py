"""Per-link parameters of a planar arm (Tables I and II of the paper)."""

from __future__ import annotations

import math
from dataclasses import dataclass

from vanet.errors import ArmError


@dataclass(frozen=True)
class Link:
    """One rigid link of a planar arm, with its revolute joint at the proximal end.

    Args:
        length: Link length [m], > 0.
        mass: Link mass [kg], > 0.
        com: Distance of the centre of mass from the proximal joint along the link [m].
        inertia: Moment of inertia about the centre of mass, perpendicular to the plane [kg m^2].
        limits: Joint range (θ_min, θ_max) [rad] of the link's joint, θ_min < θ_max.
    """

    length: float
    mass: float = 1.0
    com: float | None = None
    inertia: float | None = None
    limits: tuple[float, float] = (-math.pi, math.pi)

    def __post_init__(self) -> None:
        if not self.length > 0:
            raise ArmError(f"link length must be > 0, got {self.length!r}")
        if not self.mass > 0:
            raise ArmError(f"link mass must be > 0, got {self.mass!r}")
        if self.com is None:
            object.__setattr__(self, "com", self.length / 2)
        if self.inertia is None:
            object.__setattr__(self, "inertia", self.mass * self.length**2 / 12)
        if self.inertia < 0:
            raise ArmError(f"link inertia must be >= 0, got {self.inertia!r}")
        lo, hi = self.limits
        if not lo < hi:
            raise ArmError(f"joint limits need min < max, got ({lo}, {hi})")
