"""Per-link parameters of a planar arm (Tables I and II of the paper)."""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import NoReturn

from vanet.errors import ArmArgumentError


@dataclass(frozen=True)
class Link:
    """One rigid link of a planar arm, with its revolute joint at the proximal end.

    Args:
        length: Link length [m], > 0.
        mass: Link mass [kg], > 0.
        com: Distance of the centre of mass from the proximal joint along the link [m], in
            [0, length] (default: the middle).
        inertia: Moment of inertia about the centre of mass, perpendicular to the plane [kg m^2],
            >= 0 (default: a uniform rod's, m l²/12).
        limits: Joint range (θ_min, θ_max) [rad] of the link's joint, θ_min < θ_max.

    Raises:
        ArmArgumentError: An argument is out of its range (the error names it).
    """

    length: float
    mass: float = 1.0
    com: float | None = None
    inertia: float | None = None
    limits: tuple[float, float] = (-math.pi, math.pi)

    def __post_init__(self) -> None:
        if not self.length > 0:
            _refuse("length", f"must be > 0, got {self.length!r}")
        if not self.mass > 0:
            _refuse("mass", f"must be > 0, got {self.mass!r}")
        if self.com is not None and not 0 <= self.com <= self.length:
            _refuse("com", f"must lie on the link, in [0, {self.length}], got {self.com}")
        if self.inertia is not None and not self.inertia >= 0:
            _refuse("inertia", f"must be >= 0, got {self.inertia!r}")
        lo, hi = self.limits
        if not lo < hi:
            reason = f"min must be < max, got [{lo}, {hi}]"
            raise ArmArgumentError(
                f"joint limits need min < max, got ({lo}, {hi})", "limits", reason
            )
        if self.com is None:
            object.__setattr__(self, "com", self.length / 2)
        if self.inertia is None:
            object.__setattr__(self, "inertia", self.mass * self.length**2 / 12)


def _refuse(argument: str, reason: str) -> NoReturn:
    raise ArmArgumentError(f"link {argument} {reason}", argument, reason)
