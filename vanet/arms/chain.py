"""Kinematic chains from URDF through pytorch-kinematics: the second kinematics backend.

Points are addressed as on the planar arm: ``VirtualPoint(link=k, at=a)`` is the point at fraction
``a`` of the way from the origin of movable joint k's child frame to the origin of the next movable
joint (or of the chain's end frame). Jacobians come from autograd through pytorch-kinematics' forward
kinematics, one backward pass per task coordinate.
"""

from __future__ import annotations

import math
import xml.etree.ElementTree as ET
from collections.abc import Sequence
from pathlib import Path
from typing import NamedTuple

import pytorch_kinematics as pk
import torch

from vanet.arms.link import Link
from vanet.errors import ArmError
from vanet.virtual import VirtualPoint

#: URDFs shipped with vanet.
ASSETS = Path(__file__).resolve().parents[1] / "assets"


def _resolve(urdf: str | Path, base: Path | None) -> Path:
    """Find a URDF: as given, relative to ``base``, or among the package's bundled assets."""
    candidates = [Path(urdf)]
    if base is not None:
        candidates.append(base / urdf)
    candidates.append(ASSETS / Path(urdf).name)
    for c in candidates:
        if c.is_file():
            return c
    raise ArmError(f"urdf: file {str(urdf)!r} not found")


def _origin_matrix(xyz: Sequence[float], rpy: Sequence[float]) -> torch.Tensor:
    """URDF origin as a float64 homogeneous transform: translation xyz, rotation Rz(y) Ry(p) Rx(r)."""
    r, p, y = rpy
    cr, sr, cp, sp, cy, sy = (
        math.cos(r),
        math.sin(r),
        math.cos(p),
        math.sin(p),
        math.cos(y),
        math.sin(y),
    )
    mat = torch.tensor(
        [
            [cy * cp, cy * sp * sr - sy * cr, cy * sp * cr + sy * sr, xyz[0]],
            [sy * cp, sy * sp * sr + cy * cr, sy * sp * cr - cy * sr, xyz[1]],
            [-sp, cp * sr, cp * cr, xyz[2]],
            [0.0, 0.0, 0.0, 1.0],
        ],
        dtype=torch.float64,
    )
    return mat


def _float64_chain(urdf_text: bytes, end: str) -> pk.SerialChain:
    """Build the serial chain with every joint origin read in float64.

    pytorch-kinematics parses origins in float32 (an error of ~1e-8 m on a 0.8 m link), so the
    origins are re-read here and the chain rebuilt from the corrected frames in float64.
    """
    chain = pk.build_chain_from_urdf(urdf_text)
    origins = {}
    for joint in ET.fromstring(urdf_text).iter("joint"):
        node = joint.find("origin")
        attrs = node.attrib if node is not None else {}
        xyz = [float(v) for v in attrs.get("xyz", "0 0 0").split()]
        rpy = [float(v) for v in attrs.get("rpy", "0 0 0").split()]
        origins[joint.get("name")] = _origin_matrix(xyz, rpy)
    stack = [chain._root]
    while stack:
        frame = stack.pop()
        if frame.joint.name in origins:
            frame.joint.offset = pk.Transform3d(
                matrix=origins[frame.joint.name], dtype=torch.float64
            )
        if frame.link.offset is not None:
            frame.link.offset = frame.link.offset.to("cpu", dtype=torch.float64)
        frame.joint.axis = frame.joint.axis.to(torch.float64)
        stack.extend(frame.children)
    return pk.SerialChain(chain, end, dtype=torch.float64)


class ChainStructure(NamedTuple):
    """The fixed part of a serial chain of m revolute joints.

    Frame 0 is the base, frame j (1 .. m) the child frame of movable joint j, frame m + 1 the end
    frame. Frame j's pose is ``T_j(θ) = T_{j-1}(θ) · Trans(o_{j-1}) · R_{j-1} · Rot(a_j, θ_j)`` (with
    no rotation for the end frame), so that movable joint j's origin sits at o_{j-1} in frame j-1.

    Attributes:
        axes: (m, 3) unit joint axes a_j, each in its own frame.
        rotations: (m + 1, 3, 3) fixed rotations R_j from frame j to frame j + 1 at θ_{j+1} = 0.
        offsets: (m + 1, 3) origin o_j of frame j + 1 in frame j [m]; ``offsets[0]`` is where the
            first joint sits in the base frame, ``offsets[1:]`` are the link offsets.
    """

    axes: torch.Tensor
    rotations: torch.Tensor
    offsets: torch.Tensor


class ChainArm:
    """A serial chain built with pytorch-kinematics from a URDF.

    Args:
        chain: The pytorch-kinematics serial chain.
        planar: Task coordinates are (x, y) in the base frame (the chain turns about z), else (x, y, z).
        orientation: Append the orientation: for a planar chain the link angle φ = atan2(R_10, R_00)
            [rad] (wrapped to (-π, π]); spatial orientation is not supported yet.
        links: Per-link dynamic parameters, if known (planar arms from :func:`planar_urdf`).
        name: A name for messages and files.
    """

    def __init__(
        self,
        chain: pk.SerialChain,
        planar: bool = True,
        orientation: bool = False,
        links: Sequence[Link] | None = None,
        name: str = "chain",
    ):
        if orientation and not planar:
            raise ArmError("orientation task coordinates are only supported for planar chains")
        self.chain = chain.to(dtype=torch.float64)
        self.planar = planar
        self.orientation = orientation
        self.links = tuple(links) if links is not None else None
        self.name = name
        self._frames, self._structure = self._link_segments()
        self._reach = self._structure.offsets[1:]  # (m, 3)
        lo, hi = self.chain.get_joint_limits()
        self._limits = torch.tensor([lo, hi], dtype=torch.float64).T.contiguous()

    @classmethod
    def from_urdf(
        cls,
        urdf: str | Path,
        end: str | None = None,
        links: Sequence[Link] | None = None,
        orientation: bool = False,
        planar: bool | None = None,
        base: Path | None = None,
    ) -> ChainArm:
        """Build from a URDF file (path, relative to ``base``, or a bundled asset name).

        ``end`` names the chain's end frame (default ``end_effector``); ``planar`` defaults to True
        when per-link parameters are given.
        """
        path = _resolve(urdf, base)
        text = path.read_bytes()
        try:
            chain = _float64_chain(text, end or "end_effector")
        except Exception as exc:  # noqa: BLE001 - pytorch-kinematics raises many kinds
            raise ArmError(f"{path}: cannot build a chain ({exc})") from exc
        is_planar = links is not None if planar is None else planar
        return cls(chain, planar=is_planar, orientation=orientation, links=links, name=path.stem)

    def _link_segments(self) -> tuple[list[str], ChainStructure]:
        """Movable frames and the chain's fixed structure, read from its frames at θ = 0."""
        frames = self.chain._serial_frames
        movable = [f for f in frames if f.joint.joint_type != "fixed"]
        zero = torch.zeros(1, len(movable), dtype=torch.float64)
        poses = self.chain.forward_kinematics(zero, end_only=False)
        world = [torch.eye(4, dtype=torch.float64)]  # base, movable frames, end frame
        world += [poses[f.name].get_matrix()[0] for f in (*movable, frames[-1])]
        rel = torch.stack([torch.linalg.solve(a, b) for a, b in zip(world[:-1], world[1:])])
        axes = torch.stack([f.joint.axis.to(torch.float64) for f in movable])
        axes = axes / axes.norm(dim=-1, keepdim=True)
        return [f.name for f in movable], ChainStructure(axes, rel[:, :3, :3], rel[:, :3, 3])

    def structure(self) -> ChainStructure:
        """The fixed structure of the chain: joint axes, fixed rotations and link offsets.

        With T_j the pose of movable frame j (T_0 the base frame, T_{m+1} the end frame), the chain
        is T_j(θ) = T_{j-1}(θ) Trans(o_{j-1}) R_{j-1} Rot(a_j, θ_j), see :class:`ChainStructure`.
        """
        return self._structure

    @property
    def n_joints(self) -> int:
        """m, the number of movable joints."""
        return len(self._frames)

    @property
    def task_dim(self) -> int:
        """l: 2 or 3 for a planar chain (with orientation), 3 for a spatial one."""
        return (2 if self.planar else 3) + (1 if self.orientation else 0)

    def limits(self, like: torch.Tensor | None = None) -> torch.Tensor:
        """Joint limits from the URDF [rad], (m, 2)."""
        return self._limits if like is None else self._limits.to(like)

    def lengths(self, like: torch.Tensor | None = None) -> torch.Tensor:
        """Distance from each joint to the next [m], (m,)."""
        out = self._reach.norm(dim=-1)
        return out if like is None else out.to(like)

    def _check(self, theta: torch.Tensor, points: Sequence[VirtualPoint]) -> None:
        if theta.ndim != 2 or theta.shape[-1] != self.n_joints:
            raise ArmError(f"theta must have shape (B, {self.n_joints}), got {tuple(theta.shape)}")
        for p in points:
            if p.link > self.n_joints:
                raise ArmError(f"point on link {p.link} is outside the {self.n_joints}-link chain")

    def points(self, theta: torch.Tensor, points: Sequence[VirtualPoint]) -> torch.Tensor:
        """Task coordinates of the given chain points: ``(B, m) -> (B, n, l)``."""
        self._check(theta, points)
        chain = self.chain.to(dtype=theta.dtype, device=theta.device)
        frames = chain.forward_kinematics(theta, end_only=False)
        out = []
        for p in points:
            mat = frames[self._frames[p.link - 1]].get_matrix()  # (B, 4, 4)
            local = p.at * self._reach[p.link - 1].to(theta)  # (3,)
            pos = mat[:, :3, :3] @ local + mat[:, :3, 3]  # (B, 3)
            coords = pos[:, :2] if self.planar else pos
            if self.orientation:
                phi = torch.atan2(mat[:, 1, 0], mat[:, 0, 0])
                coords = torch.cat((coords, phi[:, None]), dim=-1)
            out.append(coords)
        return torch.stack(out, dim=1)

    def joint_positions(self, theta: torch.Tensor) -> torch.Tensor:
        """Joint 1's origin, every further joint and the chain's end: ``(B, m) -> (B, m + 1, p)``.

        p is 2 for a planar chain, 3 for a spatial one [m] (no orientation coordinate).
        """
        first = VirtualPoint(1, 1.0)
        self._check(theta, [first])
        ends = [VirtualPoint(k, 1.0) for k in range(1, self.n_joints + 1)]
        chain = self.chain.to(dtype=theta.dtype, device=theta.device)
        base = chain.forward_kinematics(theta, end_only=False)[self._frames[0]].get_matrix()
        start = base[:, :3, 3][:, None, : 2 if self.planar else 3]  # (B, 1, p)
        tips = self.points(theta, ends)[..., : 2 if self.planar else 3]  # (B, m, p)
        return torch.cat((start, tips), dim=1)

    def jacobian(self, theta: torch.Tensor, points: Sequence[VirtualPoint]) -> torch.Tensor:
        """Jacobians by autograd: ``(B, m) -> (B, n, l, m)``."""
        with torch.enable_grad():
            th = theta.detach().requires_grad_(True)
            x = self.points(th, points)  # (B, n, l)
            flat = x.reshape(x.shape[0], -1)
            rows = [
                torch.autograd.grad(flat[:, r].sum(), th, retain_graph=True)[0]
                for r in range(flat.shape[1])
            ]
        jac = torch.stack(rows, dim=1)  # (B, n l, m)
        return jac.reshape(x.shape[0], x.shape[1], x.shape[2], -1)

    def __repr__(self) -> str:
        return f"ChainArm(name={self.name!r}, joints={self.n_joints}, l={self.task_dim})"
