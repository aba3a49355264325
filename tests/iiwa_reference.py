"""Independent references for the iiwa14 tests: its URDF written out by hand and read back.

Not a test module: shared by test_spatial, test_spatial_runs, test_pose and test_generate_retry
(test modules never import one another).
"""

from __future__ import annotations

import math
import xml.etree.ElementTree as ET

import numpy as np
import torch
from scipy.spatial.transform import Rotation

from vanet.arms.chain import ASSETS
from vanet.arms.virtual import VirtualPoint

F64 = torch.float64


# The iiwa 14 R820 as written in vanet/assets/iiwa14.urdf: per joint, the origin's offset along z
# from the previous joint [m] and the axis; then the flange 0.045 m above joint 7.
Z_OFFSETS = [0.1575, 0.2025, 0.2045, 0.2155, 0.1845, 0.2155, 0.081]
FLANGE = 0.045
AXES = [(0, 0, 1), (0, 1, 0), (0, 0, 1), (0, -1, 0), (0, 0, 1), (0, 1, 0), (0, 0, 1)]
LIMITS_DEG = [170, 120, 170, 120, 170, 120, 175]
EE = VirtualPoint(7)  # the flange


def within_limits(gen: torch.Generator, b: int, margin: float = 0.0) -> torch.Tensor:
    """Random postures inside the iiwa's limits [rad], (b, 7)."""
    hi = torch.tensor([math.radians(d) for d in LIMITS_DEG], dtype=torch.float64) - margin
    return (torch.rand(b, 7, generator=gen, dtype=torch.float64) * 2 - 1) * hi


def reference_frames(theta: np.ndarray) -> tuple[list[np.ndarray], np.ndarray]:
    """Independent FK: the product of the URDF's transforms, Trans(0, 0, z_k) Rot(a_k, θ_k).

    Returns the 4x4 pose of each joint frame (after its rotation) and the flange position.
    """
    t = np.eye(4)
    poses = []
    for z, axis, th in zip(Z_OFFSETS, AXES, theta):
        step = np.eye(4)
        step[2, 3] = z
        turn = np.eye(4)
        turn[:3, :3] = Rotation.from_rotvec(np.array(axis, dtype=float) * th).as_matrix()
        t = t @ step @ turn
        poses.append(t)
    return poses, t[:3, :3] @ np.array([0.0, 0.0, FLANGE]) + t[:3, 3]


def urdf_limits() -> tuple[np.ndarray, np.ndarray]:
    """(7, 2) position limits [rad] and (7,) velocity limits [rad/s], read from the URDF itself."""
    root = ET.parse(ASSETS / "iiwa14.urdf").getroot()
    tags = [j.find("limit") for j in root.iter("joint") if j.get("type") == "revolute"]
    pos = np.array([[float(t.get("lower")), float(t.get("upper"))] for t in tags])
    return pos, np.array([float(t.get("velocity")) for t in tags])


def benchmark_goals(iiwa, which: list[int]) -> tuple[torch.Tensor, torch.Tensor]:
    """Flange poses (p, R) of ``benchmarks/poses.py``'s seeded postures number ``which``."""
    lim = iiwa.limits()
    draw = torch.rand(1024, 7, generator=torch.Generator().manual_seed(2026), dtype=F64)
    p, r = iiwa.frames(lim[:, 0] + draw[which] * (lim[:, 1] - lim[:, 0]), [EE])
    return p[:, 0], r[:, 0]
