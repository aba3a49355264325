"""The URDF chains the dynamics tests run on, and random states for them.

Not a test module: shared by test_chain_dynamics and test_mujoco_plant (test modules never import
one another).
"""

from __future__ import annotations

import math

import torch

from vanet.arms.chain import ASSETS
from vanet.dynamics.planar_dynamics import STANDARD_GRAVITY

F64 = torch.float64
VERTICAL = (0.0, -STANDARD_GRAVITY, 0.0)  # the planar arms move in the vertical x-y plane
DOWN = (0.0, 0.0, -STANDARD_GRAVITY)


#: name -> (URDF file, gravity in its base frame)
CHAINS = {
    "table1": (str(ASSETS / "planar3_table1.urdf"), VERTICAL),
    "planar5": (str(ASSETS / "planar5.urdf"), VERTICAL),
    "iiwa14": (str(ASSETS / "iiwa14.urdf"), DOWN),
    "random": (None, (1.0, -2.0, -9.0)),
}


def random_state(gen: torch.Generator, b: int, m: int) -> tuple[torch.Tensor, torch.Tensor]:
    theta = (torch.rand(b, m, generator=gen, dtype=F64) * 2 - 1) * math.pi
    dtheta = torch.randn(b, m, generator=gen, dtype=F64) * 2
    return theta, dtheta
