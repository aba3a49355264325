r"""A structurally customised network for spatial chains: the spatial analogue of Fig. 5(b).

The planar networks of Fig. 5 compute fixed sums of joint angles, pass them through sinusoidal
units and weight the result by the link lengths, the only trainable weights. For a spatial chain
with known joint axes the same idea reads, recursively as in eqs. (22)/(23),

.. math::

    R_j = R_{j-1}\, \bar R_{j-1}\, \mathrm{Rot}(a_j, θ_j), \qquad
    x^{j+1} = x^j + R_j\, o_j, \qquad x^1 = o_0,

where Rot is Rodrigues' rotation (the sinusoidal units: I + sin θ K + (1 − cos θ) K²), the axes
a_j, fixed rotations R̄_j and the base offset o_0 (where joint 1 sits, the mounting) are fixed,
and the link offsets o_1 .. o_m ∈ R³ are the trainable weights. A point at fraction a along link k
is x^k + a R_k o_k. The outputs are linear in the offsets, so E_v (3) is a quadratic in them and
back-propagation converges to the chain's true offsets: the trained network doubles as a
calibration of the arm's link offsets.

The offsets are identifiable when every joint 2 .. m and the end-effector are points of the set:
the difference of consecutive points is R_k o_k with R_k known. With fewer points the component of
o_k along a joint axis trades with its neighbours' (see docs/spatial.md).
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import TYPE_CHECKING

import torch
from torch import nn

from vanet.errors import ArmError
from vanet.networks.base import KinematicsNetwork
from vanet.virtual import VirtualPoint

if TYPE_CHECKING:  # pytorch-kinematics is slow to import; the network only reads the structure
    from vanet.arms.chain import ChainArm


def axis_rotation(axis: torch.Tensor, theta: torch.Tensor) -> torch.Tensor:
    """Rodrigues' formula: rotation by ``theta`` [rad] about the unit ``axis``, ``(B,) -> (B, 3, 3)``."""
    x, y, z = axis.unbind()
    zero = torch.zeros_like(x)
    k = torch.stack((zero, -z, y, z, zero, -x, -y, x, zero)).reshape(3, 3)  # (3, 3) cross matrix
    eye = torch.eye(3, dtype=theta.dtype, device=theta.device)
    s, c = theta.sin()[:, None, None], theta.cos()[:, None, None]
    return eye + s * k + (1 - c) * (k @ k)


class SpatialNetwork(KinematicsNetwork):
    """Learnable link offsets on a product of rotations about a chain's known joint axes.

    Args:
        arm: The spatial :class:`~vanet.arms.chain.ChainArm` whose axes, fixed rotations and base
            offset the network takes as its fixed structure (its link offsets are not used).
        points: The virtual end-points of the held subsystems.
        offsets: Initial link offsets o_1 .. o_m, (m, 3) [m]; default uniform in [0, 1) per
            component, as the paper's initial weights.
        generator: Random generator for the default initial offsets.

    Attributes:
        offsets: (m, 3) trainable link offsets [m], o_k in the frame of joint k.
    """

    kind = "spatial"
    axes: torch.Tensor
    rotations: torch.Tensor
    base: torch.Tensor

    def __init__(
        self,
        arm: ChainArm,
        points: Sequence[VirtualPoint],
        offsets: torch.Tensor | None = None,
        generator: torch.Generator | None = None,
    ):
        if not hasattr(arm, "structure") or arm.planar or arm.orientation:
            raise ArmError("the spatial network needs a spatial ChainArm with position coordinates")
        super().__init__(points, arm.n_joints, arm.task_dim)
        for p in self.points:
            if p.link > arm.n_joints:
                raise ArmError(f"point on link {p.link} is outside the {arm.n_joints}-link chain")
        self.arm = arm
        structure = arm.structure()
        self.register_buffer("axes", structure.axes.clone())
        self.register_buffer("rotations", structure.rotations[:-1].clone())
        self.register_buffer("base", structure.offsets[0].clone())
        m = arm.n_joints
        if offsets is None:
            offsets = torch.rand(m, 3, generator=generator, dtype=torch.float64)
        if offsets.shape != (m, 3):
            raise ArmError(f"offsets must have shape ({m}, 3), got {tuple(offsets.shape)}")
        self.offsets = nn.Parameter(offsets.detach().clone())

    @classmethod
    def exact(cls, arm: ChainArm, points: Sequence[VirtualPoint]) -> SpatialNetwork:
        """The network with its offsets set to the arm's true link offsets."""
        return cls(arm, points, offsets=arm.structure().offsets[1:])

    def learned_offsets(self) -> torch.Tensor:
        """The trained link offsets o_1 .. o_m, (m, 3) [m] (compare ``arm.structure().offsets[1:]``)."""
        return self.offsets.detach().clone()

    def learned_link_lengths(self) -> torch.Tensor:
        """|o_k|, the distance from joint k to the next joint [m], (m,) (compare ``arm.lengths()``)."""
        return self.offsets.detach().norm(dim=-1)

    def forward(self, theta: torch.Tensor) -> torch.Tensor:
        """Every held point, recursively as (22)/(23): ``(B, m) -> (B, n, 3)`` [m]."""
        if theta.ndim != 2 or theta.shape[-1] != self.n_joints:
            raise ArmError(f"theta must have shape (B, {self.n_joints}), got {tuple(theta.shape)}")
        b = theta.shape[0]
        offsets = self.offsets.to(theta.dtype)
        rot = torch.eye(3, dtype=theta.dtype, device=theta.device).expand(b, 3, 3)
        pos = self.base.to(theta).expand(b, 3)
        origins, frames = [], []  # joint k's origin x^k (B, 3) and frame R_k (B, 3, 3)
        for j in range(self.n_joints):
            turn = axis_rotation(self.axes[j].to(theta), theta[:, j])
            rot = rot @ self.rotations[j].to(theta) @ turn
            origins.append(pos)
            frames.append(rot)
            pos = pos + rot @ offsets[j]
        out = [
            origins[p.link - 1] + p.at * (frames[p.link - 1] @ offsets[p.link - 1])
            for p in self.points
        ]
        return torch.stack(out, dim=1)

    def select(self, indices: Sequence[int]) -> SpatialNetwork:
        """The subsystems ``indices``, sharing this network's offsets."""
        net = SpatialNetwork(self.arm, [self.points[i] for i in indices], offsets=self.offsets)
        net.offsets = self.offsets
        return net


__all__ = ["SpatialNetwork", "axis_rotation"]
