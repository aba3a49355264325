"""The URDF chains the dynamics tests run on, and random states for them.

Not a test module: shared by test_chain_dynamics and test_mujoco_plant (test modules never import
one another).
"""

from __future__ import annotations

import math

import numpy as np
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


def random_urdf(seed: int = 15) -> str:
    """A 6-joint spatial chain that uses every part of the reader.

    Joint and inertial origins with arbitrary rpy, full inertia tensors, oblique axes, a prismatic
    joint, a massive link fixed between two movable joints, a side link fixed to a body, and a
    base with mass (which must not count).
    """
    rng = np.random.default_rng(seed)
    out = ['<robot name="random">', f'<link name="base">{_inertial(rng)}</link>']
    parent = "base"
    for k in range(1, 7):
        kind = "prismatic" if k == 3 else "revolute"
        axis = rng.normal(size=3)
        axis = " ".join(repr(float(v)) for v in axis / np.linalg.norm(axis))
        out += [
            f'<link name="l{k}">{_inertial(rng)}</link>',
            f'<joint name="j{k}" type="{kind}"><parent link="{parent}"/><child link="l{k}"/>'
            f'{_origin(rng)}<axis xyz="{axis}"/>'
            '<limit lower="-3" upper="3" effort="1" velocity="1"/></joint>',
        ]
        parent = f"l{k}"
        if k == 2:  # a fused link between joints 2 and 3
            out += [
                f'<link name="fused">{_inertial(rng)}</link>',
                f'<joint name="fix" type="fixed"><parent link="l2"/><child link="fused"/>'
                f"{_origin(rng)}</joint>",
            ]
            parent = "fused"
        if k == 4:  # a side link on body 4, off the chain
            out += [
                f'<link name="side">{_inertial(rng)}</link>',
                f'<joint name="side_fix" type="fixed"><parent link="l4"/><child link="side"/>'
                f"{_origin(rng)}</joint>",
            ]
    out.append("</robot>")
    return "\n".join(out)


def _origin(rng: np.random.Generator, scale: float = 0.3) -> str:
    xyz = " ".join(repr(float(v)) for v in rng.uniform(-scale, scale, 3))
    rpy = " ".join(repr(float(v)) for v in rng.uniform(-math.pi, math.pi, 3))
    return f'<origin xyz="{xyz}" rpy="{rpy}"/>'


def _inertial(rng: np.random.Generator) -> str:
    a = rng.normal(size=(3, 3)) * 0.2
    second = a @ a.T + 0.01 * np.eye(3)  # Σ m r rᵀ of some mass distribution
    tensor = np.trace(second) * np.eye(3) - second  # its inertia: full, physical (A + B >= C)
    (xx, xy, xz), (_, yy, yz), (_, _, zz) = tensor.tolist()
    mass = float(rng.uniform(0.5, 3.0))
    return (
        f"<inertial>{_origin(rng, 0.1)}<mass value='{mass!r}'/>"
        f"<inertia ixx='{xx!r}' ixy='{xy!r}' ixz='{xz!r}' iyy='{yy!r}' iyz='{yz!r}' izz='{zz!r}'/>"
        "</inertial>"
    )
