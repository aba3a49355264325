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

The input Jacobian is the geometric one of a revolute chain: with ω_j = R_j a_j joint j's axis and
x^j its origin in the base frame, column j of a point X on link k is ω_j × (X − x^j) for j <= k
and zero beyond (:func:`chain_kinematics`, which the exact network of a URDF chain shares).
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import TYPE_CHECKING, NamedTuple

import torch
from torch import nn

from vanet.arms.virtual import VirtualPoint
from vanet.errors import ArmArgumentError, ArmError
from vanet.networks.base import KinematicsNetwork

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


class ChainKinematics(NamedTuple):
    """Points of a revolute chain, their Jacobians and the frames they came from.

    The frames and axes keep the batch last (the layout :func:`chain_kinematics` computes in).

    Attributes:
        points: (B, n, 3) positions [m].
        jacobian: (B, n, 3, m) ∂points/∂θ [m/rad].
        frames: (m, 3, 3, B) R_j, the rotation of joint j's frame in the base frame.
        omega: (m, 3, B) ω_j = R_j a_j, joint j's unit axis in the base frame.
    """

    points: torch.Tensor
    jacobian: torch.Tensor
    frames: torch.Tensor
    omega: torch.Tensor


def rotation_basis(axes: torch.Tensor, rotations: torch.Tensor) -> torch.Tensor:
    """R̄_{j-1} Rot(a_j, θ_j) = R̄ + sin θ_j R̄K_j + (1 − cos θ_j) R̄K_j² as a linear map.

    Args:
        axes: (m, 3) unit joint axes a_j (K_j their cross-product matrices).
        rotations: (m, 3, 3) fixed rotations R̄_0 .. R̄_{m-1}.

    Returns:
        (m, 9, 3): joint j's matrix times (1, sin θ_j, 1 − cos θ_j) is R̄_{j-1} Rot(a_j, θ_j),
        flattened row by row.
    """
    m = axes.shape[0]
    x, y, z = axes.unbind(-1)
    zero = torch.zeros_like(x)
    k = torch.stack((zero, -z, y, z, zero, -x, -y, x, zero), -1).reshape(m, 3, 3)
    rk = rotations @ k
    return torch.stack((rotations, rk, rk @ k), dim=-1).reshape(m, 9, 3)


def _products(a: torch.Tensor, b: torch.Tensor) -> torch.Tensor:
    """Many small products a b with the batch last: ``(j, p, 3, B) x (j, 3, q, B) -> (j, p, q, B)``.

    Three broadcast multiply-adds along the contiguous batch (small batched matrix products are
    slow on the CPU); ``b`` may have a batch of 1.
    """
    out = a[:, :, 0, None] * b[:, None, 0]
    out.addcmul_(a[:, :, 1, None], b[:, None, 1])
    return out.addcmul_(a[:, :, 2, None], b[:, None, 2])


def chain_kinematics(
    theta: torch.Tensor,
    basis: torch.Tensor,
    axes: torch.Tensor,
    base: torch.Tensor,
    offsets: torch.Tensor,
    link: torch.Tensor,
    at: torch.Tensor,
) -> ChainKinematics:
    """Points x^k + a R_k o_k of a revolute chain and their geometric Jacobians, in one pass.

    The frames R_j = R_{j-1} R̄_{j-1} Rot(a_j, θ_j) are a running product, computed in log2(m)
    rounds of 3 x 3 products (a prefix scan); then x^{j+1} = x^j + R_j o_j is a cumulative sum and
    column j of a point X on link k is ω_j × (X − x^j) for j <= k (module docstring). The work
    runs with the batch as the last, contiguous axis.

    Args:
        theta: (B, m) joint angles [rad].
        basis: :func:`rotation_basis` of the chain, (m, 9, 3).
        axes: (m, 3) unit joint axes a_j, each in its own frame.
        base: (3,) joint 1's origin x^1 = o_0 [m].
        offsets: (m, 3) link offsets o_1 .. o_m [m].
        link: (n,) 0-based link of each point.
        at: (n,) fraction of each point along its link.

    Returns:
        The :class:`ChainKinematics`, in θ's dtype and device.
    """
    b, m = theta.shape
    th = theta.T  # (m, B)
    units = torch.stack((torch.ones_like(th), th.sin(), 1.0 - th.cos()), dim=1)  # (m, 3, B)
    frames = torch.bmm(basis, units).view(m, 3, 3, b)  # R̄_{j-1} Rot(a_j, θ_j)
    span = 1
    while span < m:  # prefix products: frames[j] = Π_{i <= j} R̄_{i-1} Rot(a_i, θ_i)
        frames = torch.cat((frames[:span], _products(frames[:-span], frames[span:])))
        span *= 2
    fixed = torch.stack((axes, offsets), dim=-1)[..., None]  # (m, 3, 2, 1)
    turned = _products(frames, fixed)  # (m, 3, 2, B): ω_j and R_j o_j
    omega, reach = turned[:, :, 0], turned[:, :, 1]
    origins = base[:, None] + torch.cumsum(reach, dim=0) - reach  # (m, 3, B): x^j
    x = origins[link] + at[:, None, None] * reach[link]  # (n, 3, B)
    lever = x[:, None] - origins  # (n, m, 3, B): X − x^j
    cols = torch.linalg.cross(omega.expand_as(lever), lever, dim=2)
    moves = torch.arange(m, device=theta.device)[None, :] <= link[:, None]  # (n, m)
    jac = (cols * moves[:, :, None, None]).permute(3, 0, 2, 1).contiguous()  # (B, n, 3, m)
    return ChainKinematics(x.permute(2, 0, 1), jac, frames, omega)


def chain_constants(
    axes: torch.Tensor,
    rotations: torch.Tensor,
    base: torch.Tensor,
    points: Sequence[VirtualPoint],
    like: torch.Tensor,
) -> tuple:
    """The fixed arguments of :func:`chain_kinematics` in ``like``'s dtype and device.

    Returns:
        (basis, axes, base, link, at) as :func:`chain_kinematics` takes them.
    """
    axes, rotations, base = (t.to(like) for t in (axes, rotations, base))
    link = torch.tensor([p.link - 1 for p in points], device=like.device)
    at = torch.tensor([p.at for p in points], dtype=like.dtype, device=like.device)
    return rotation_basis(axes, rotations), axes, base, link, at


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
    axes: torch.Tensor  # buffers: (m, 3) axes, (m, 3, 3) fixed rotations, (3,) base offset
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
            reason = "the spatial network needs a spatial ChainArm with position coordinates"
            raise ArmArgumentError(reason, "arm", reason)
        super().__init__(points, arm.n_joints, arm.task_dim)
        self.arm = arm
        structure = arm.structure()
        self.register_buffer("axes", structure.axes.clone())
        self.register_buffer("rotations", structure.rotations[:-1].clone())
        self.register_buffer("base", structure.offsets[0].clone())
        m = arm.n_joints
        if offsets is None:
            offsets = torch.rand(m, 3, generator=generator, dtype=torch.float64)
        if offsets.shape != (m, 3) or not bool(torch.isfinite(offsets).all()):
            reason = f"must be finite with shape ({m}, 3), got shape {tuple(offsets.shape)}"
            raise ArmArgumentError(f"offsets {reason}", "offsets", reason)
        self.offsets = nn.Parameter(offsets.detach().clone())
        self._forms: dict = {}  # the fixed tensors of points_and_jacobian per (dtype, device)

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

    def points_and_jacobian(self, theta: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        """Every held point and its geometric Jacobian in closed form (:func:`chain_kinematics`).

        Args:
            theta: (B, m) joint angles [rad].

        Returns:
            points (B, n, 3) [m] and jacobian (B, n, 3, m) [m/rad], in θ's dtype and device, not
            requiring grad.
        """
        if theta.ndim != 2 or theta.shape[-1] != self.n_joints:
            raise ArmError(f"theta must have shape (B, {self.n_joints}), got {tuple(theta.shape)}")
        key = (theta.dtype, theta.device)
        with torch.no_grad():
            if key not in self._forms:
                self._forms[key] = chain_constants(
                    self.axes, self.rotations, self.base, self.points, theta
                )
            basis, axes, base, link, at = self._forms[key]
            offsets = self.offsets.detach().to(theta)
            kin = chain_kinematics(theta.detach(), basis, axes, base, offsets, link, at)
        return kin.points, kin.jacobian

    def select(self, indices: Sequence[int]) -> SpatialNetwork:
        """The subsystems ``indices``, sharing this network's offsets."""
        net = SpatialNetwork(self.arm, [self.points[i] for i in indices], offsets=self.offsets)
        net.offsets = self.offsets
        return net


__all__ = [
    "ChainKinematics",
    "SpatialNetwork",
    "axis_rotation",
    "chain_constants",
    "chain_kinematics",
    "rotation_basis",
]
