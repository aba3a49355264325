"""Kinematic chains from URDF through pytorch-kinematics: the second kinematics backend.

Points are addressed as on the planar arm: ``VirtualPoint(link=k, at=a)`` is the point at fraction
``a`` of the way from the origin of movable joint k's child frame to the origin of the next movable
joint (or of the chain's end frame). Its frame is link k's (movable joint k's child frame), except
for the end-effector (k = m, a = 1), whose frame is the chain's end frame (the flange or tool).

Task coordinates: (x, y) or (x, y, φ) for a planar chain (φ the link angle); (x, y, z) for a
spatial one, or with ``orientation`` the pose (x, y, z, φ_x, φ_y, φ_z), l = 6, where φ = log R is the
rotation vector of the point's frame in the base frame (:func:`vanet.arms.rotations.log`, |φ| <= π).
Differences of rotation vectors are not rotation errors: a pose subsystem measures its error with
:func:`vanet.generation.pose.pose_error` (docs/spatial.md). Jacobians are the closed-form geometric Jacobian
(:meth:`ChainArm.geometric_jacobian`), composed for φ with the inverse right Jacobian of SO(3).
"""

from __future__ import annotations

import math
import xml.etree.ElementTree as ET
from collections.abc import Sequence
from pathlib import Path
from typing import NamedTuple

import pytorch_kinematics as pk
import torch

from vanet.arms import rotations
from vanet.arms.frames import chain_poses, motion_basis
from vanet.arms.link import Link
from vanet.arms.virtual import VirtualPoint
from vanet.errors import ArmArgumentError, ArmError

#: URDFs shipped with vanet.
ASSETS = Path(__file__).resolve().parents[1] / "assets"


def _resolve(urdf: str | Path, base: Path | None) -> Path:
    """Find a URDF: as given, relative to ``base``, or (a bare file name) a bundled asset.

    A path with a directory part is that file or an error: never a bundled file of its name.
    """
    candidates = [Path(urdf)]
    if base is not None:
        candidates.append(base / urdf)
    if Path(urdf).name == str(urdf):
        candidates.append(ASSETS / str(urdf))
    for c in candidates:
        if c.is_file():
            return c
    reason = f"file {str(urdf)!r} not found"
    raise ArmArgumentError(f"urdf: {reason}", "urdf", reason)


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
            [rad] (wrapped to (-π, π]), for a spatial one the rotation vector φ = log R [rad] of
            the point's frame (l = 6, see the module docstring).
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
        for argument, flag in (("planar", planar), ("orientation", orientation)):
            if not isinstance(flag, bool):
                reason = f"must be True or False, got {flag!r}"
                raise ArmArgumentError(f"{argument}: {reason}", argument, reason)
        self.chain = chain.to(dtype=torch.float64)
        self.planar = planar
        self.orientation = orientation
        self.links = tuple(links) if links is not None else None
        self.name = name
        self._frames, self._structure = self._link_segments()
        if self.links is not None and len(self.links) != self.n_joints:
            reason = f"expected one per joint ({self.n_joints}), got {len(self.links)}"
            raise ArmArgumentError(f"links: {reason}", "links", reason)
        self._reach = self._structure.offsets[1:]  # (m, 3)
        fixed = torch.eye(4, dtype=torch.float64).repeat(self.n_joints + 1, 1, 1)
        fixed[:, :3, :3], fixed[:, :3, 3] = self._structure.rotations, self._structure.offsets
        revolute = torch.ones(self.n_joints, dtype=torch.bool)
        basis = motion_basis(fixed[:-1], self._structure.axes, revolute)
        self._tree = (fixed[:-1, None], basis, fixed[-1])  # X_j = Trans(o_{j-1}) R_{j-1}, the end's
        lo, hi = self.chain.get_joint_limits()
        self._limits = torch.tensor([lo, hi], dtype=torch.float64).T.contiguous()
        for j, (low, high) in enumerate(self._limits.tolist()):
            if not low <= high:
                raise ArmError(
                    f"{name}: joint {j + 1} ({self._frames[j]}) has limits lower {low:g} > upper "
                    f"{high:g} rad"
                )
        self._check_structure()
        lo, hi = self.chain.get_joint_velocity_limits()
        self._velocity = torch.tensor([lo, hi], dtype=torch.float64).T.contiguous()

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
        for f in movable:
            if f.joint.joint_type != "revolute":
                kind = f.joint.joint_type
                raise ArmError(
                    f"joint {f.joint.name!r} is {kind}: only revolute joints are supported"
                )
        zero = torch.zeros(1, len(movable), dtype=torch.float64)
        poses = self.chain.forward_kinematics(zero, end_only=False)
        world = [torch.eye(4, dtype=torch.float64)]  # base, movable frames, end frame
        world += [poses[f.name].get_matrix()[0] for f in (*movable, frames[-1])]
        rel = torch.stack([torch.linalg.solve(a, b) for a, b in zip(world[:-1], world[1:])])
        axes = torch.stack([f.joint.axis.to(torch.float64) for f in movable])
        axes = axes / axes.norm(dim=-1, keepdim=True)
        return [f.name for f in movable], ChainStructure(axes, rel[:, :3, :3], rel[:, :3, 3])

    def _check_structure(self) -> None:
        """Refuse a chain whose frames the structure's recursion does not reproduce."""
        theta = torch.linspace(0.3, 1.1, self.n_joints, dtype=torch.float64)[None]
        frames = self.chain.forward_kinematics(theta, end_only=False)
        names = (*self._frames, self.chain._serial_frames[-1].name)
        mats = torch.stack([frames[n].get_matrix()[0] for n in names])  # (m + 1, 4, 4)
        rots, orgs = self._poses(theta)
        err = max(
            float((mats[:, :3, :3] - rots[0]).abs().max()),
            float((mats[:, :3, 3] - orgs[0]).abs().max()),
        )
        if not err < 1e-9:
            raise ArmError(
                f"chain {self.name!r}: its frames do not follow T_j = T_(j-1) O_j Rot(a_j, θ_j)"
            )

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
        """l: 2 or 3 for a planar chain (with orientation), 3 or 6 for a spatial one."""
        if self.planar:
            return 3 if self.orientation else 2
        return 6 if self.orientation else 3

    @property
    def frame_dim(self) -> int:
        """Degrees of freedom of a rigid frame in the task space: 3 in the plane, 6 in space."""
        return 3 if self.planar else 6

    @property
    def joint_names(self) -> tuple[str, ...]:
        """The URDF names of the movable joints, base outwards."""
        return tuple(self.chain.get_joint_parameter_names())

    def velocity_limits(self, like: torch.Tensor | None = None) -> torch.Tensor:
        """Joint velocity limits from the URDF's ``<limit velocity>`` [rad/s], (m, 2) as (min, max).

        ±inf for a joint whose URDF gives none.
        """
        return self._velocity if like is None else self._velocity.to(like)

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

    def _poses(self, theta: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        """Movable frames 1..m and the end frame in the base frame, by the chain's structure.

        T_j = T_{j-1} Trans(o_{j-1}) R_{j-1} Rot(a_j, θ_j) (:class:`ChainStructure`), all joints
        at once (:func:`vanet.arms.frames.chain_poses`), and the end frame T_m Trans(o_m) R_m.

        Returns:
            (B, m + 1, 3, 3) rotations and (B, m + 1, 3) origins [m].
        """
        tree, basis, end = (t.to(theta) for t in self._tree)
        poses = chain_poses(theta, tree, basis)  # (m, B, 4, 4)
        poses = torch.cat((poses, (poses[-1] @ end)[None]), 0).transpose(0, 1)  # (B, m + 1, 4, 4)
        return poses[..., :3, :3], poses[..., :3, 3]

    def _frames_of(self, poses, points: Sequence[VirtualPoint]):
        """Positions (B, n, 3) and frame rotations (B, n, 3, 3) of the points, from :meth:`_poses`."""
        rots, orgs = poses
        m = self.n_joints
        link = [p.link - 1 for p in points]
        local = torch.stack([p.at * self._reach[p.link - 1] for p in points]).to(orgs)  # (n, 3)
        rot = rots[:, link]  # (B, n, 3, 3)
        pos = orgs[:, link] + (rot @ local[..., None])[..., 0]
        ends = [k for k, p in enumerate(points) if p.link == m and p.at == 1.0]
        if ends:  # the end-effector's frame is the chain's end frame
            rot = rot.clone()
            rot[:, ends] = rots[:, m : m + 1]
        return pos, rot

    def frames(
        self, theta: torch.Tensor, points: Sequence[VirtualPoint]
    ) -> tuple[torch.Tensor, torch.Tensor]:
        """Position and orientation of the points' frames in the base frame.

        Args:
            theta: (B, m) joint angles [rad].
            points: The n points.

        Returns:
            (B, n, 3) positions [m] and (B, n, 3, 3) rotation matrices (the point's link frame;
            the chain's end frame for the end-effector).
        """
        self._check(theta, points)
        return self._frames_of(self._poses(theta), points)

    def frames_and_jacobian(
        self, theta: torch.Tensor, points: Sequence[VirtualPoint]
    ) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor]:
        """:meth:`frames` and :meth:`geometric_jacobian` from one forward pass.

        Column j of a point x on link k is (ω_j × (x − o_j), ω_j) for j <= k and zero beyond, with
        o_j the origin and ω_j = R_j a_j the axis of joint j in the base frame; the linear rows are
        ∂x/∂θ and the angular ones give Ṙ = [J_ω θ̇]× R.

        Returns:
            (B, n, 3) positions [m], (B, n, 3, 3) rotations and the (B, n, 6, m) geometric
            Jacobian, rows (v_x, v_y, v_z, ω_x, ω_y, ω_z) [m/rad, rad/rad].
        """
        self._check(theta, points)
        poses = self._poses(theta)
        pos, rot = self._frames_of(poses, points)
        m = self.n_joints
        axes = self._structure.axes.to(theta)  # (m, 3), each in its own frame
        omega = (poses[0][:, :m] @ axes[..., None])[..., 0]  # (B, m, 3)
        lin = torch.linalg.cross(omega[:, None], pos[:, :, None] - poses[1][:, None, :m])
        link = torch.tensor([p.link for p in points], device=theta.device)
        mask = (torch.arange(m, device=theta.device)[None] < link[:, None]).to(theta)  # (n, m)
        jac = torch.cat((lin, omega[:, None].expand_as(lin)), -1) * mask[..., None]
        return pos, rot, jac.transpose(-1, -2)  # (B, n, 6, m)

    def geometric_jacobian(
        self, theta: torch.Tensor, points: Sequence[VirtualPoint]
    ) -> torch.Tensor:
        """The geometric Jacobian of the points' frames: ``(B, m) -> (B, n, 6, m)``.

        See :meth:`frames_and_jacobian`.
        """
        return self.frames_and_jacobian(theta, points)[2]

    def points(self, theta: torch.Tensor, points: Sequence[VirtualPoint]) -> torch.Tensor:
        """Task coordinates of the given chain points: ``(B, m) -> (B, n, l)``."""
        pos, rot = self.frames(theta, points)
        coords = pos[..., :2] if self.planar else pos
        if not self.orientation:
            return coords
        if self.planar:
            phi = torch.atan2(rot[..., 1, 0], rot[..., 0, 0])[..., None]
        else:
            phi = rotations.log(rot)
        return torch.cat((coords, phi), dim=-1)

    def joint_positions(self, theta: torch.Tensor) -> torch.Tensor:
        """Joint 1's origin, every further joint and the chain's end: ``(B, m) -> (B, m + 1, p)``.

        p is 2 for a planar chain, 3 for a spatial one [m] (no orientation coordinate).
        """
        self._check(theta, [])
        _, origins = self._poses(theta)  # joint 1 .. m and the end frame, (B, m + 1, 3)
        return origins[..., : 2 if self.planar else 3]

    def jacobian(self, theta: torch.Tensor, points: Sequence[VirtualPoint]) -> torch.Tensor:
        """Jacobians ∂X/∂θ of the task coordinates, in closed form: ``(B, m) -> (B, n, l, m)``.

        The rows of :meth:`geometric_jacobian` that the coordinates use: (x, y) and the z
        angular row for a planar chain (the chain turns about z), the linear rows for a spatial
        one and, with ``orientation``, J_r(φ)^{-1} Rᵀ J_ω for φ = log R (from R(θ + dθ) =
        exp[J_ω dθ]× R = R exp[Rᵀ J_ω dθ]× and exp(φ + dφ) = exp(φ) exp(J_r(φ) dφ)).
        """
        _, rot, geo = self.frames_and_jacobian(theta, points)
        if self.planar:
            return geo[:, :, [0, 1, 5] if self.orientation else [0, 1]]
        if not self.orientation:
            return geo[:, :, :3]
        phi = rotations.log(rot)
        body = rot.mT @ geo[:, :, 3:]  # Rᵀ J_ω, (B, n, 3, m)
        return torch.cat((geo[:, :, :3], rotations.right_jacobian_inverse(phi) @ body), -2)

    def __repr__(self) -> str:
        return f"ChainArm(name={self.name!r}, joints={self.n_joints}, l={self.task_dim})"
