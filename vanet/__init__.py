"""vanet: virtual-arm networks for redundant manipulators (Tsuji, Nakayama & Ito, 1997)."""

from vanet.arms import Link, PlanarArm
from vanet.errors import ArmError, CheckpointError, ConfigError, VanetError
from vanet.virtual import Case, CaseReport, VirtualArmSet, VirtualPoint

__version__ = "0.1.0"

__all__ = [
    "ArmError",
    "Case",
    "CaseReport",
    "CheckpointError",
    "ConfigError",
    "Link",
    "PlanarArm",
    "VanetError",
    "VirtualArmSet",
    "VirtualPoint",
    "__version__",
]
