"""The rigid-body model of a serial chain, read from URDF in float64: joint frames and inertials.

A URDF is a tree of links joined by joints. vanet's dynamics take the robot as a *serial chain of
bodies*: body 0 is the base (the root link and every link fixed to it), body k (1 .. m) is the child
link of movable joint k together with every link attached to it by fixed joints, and each body
carries at most one movable joint onwards. Fixed joints are fused: a fused link's inertia is moved
into its body (parallel-axis theorem), and the fixed transforms on the way to the next movable joint
are folded into that joint's tree transform. So the model is, for k = 1 .. m,

.. math::  ⁰T_k(θ) = ⁰T_{k-1}(θ) X_k J_k(θ_k),
           J_k = Rot(a_k, θ_k) (revolute)  or  Trans(θ_k a_k) (prismatic),

with X_k = (R_k, o_k) the fixed pose of joint k's frame in body k-1's frame (its URDF origin, after the fused
fixed joints) and a_k the unit axis in joint k's frame. Body k's frame is joint k's frame after
the motion; its inertial is mass m_k [kg], centre of mass c_k [m] and rotational inertia I_k about
the centre of mass [kg m²], both in body k's frame (the URDF's inertial ``rpy`` applied).

Everything is parsed from the text in float64 (pytorch-kinematics parses in float32, see
:mod:`vanet.arms.chain`). ``continuous`` joints are revolute joints without limits.
"""

from __future__ import annotations

import math
import xml.etree.ElementTree as ET
from pathlib import Path
from typing import NamedTuple

import torch

from vanet.arms.chain import _origin_matrix, _resolve
from vanet.errors import ArmError

F64 = torch.float64
KINDS = {"revolute": "revolute", "continuous": "revolute", "prismatic": "prismatic"}


class ChainModel(NamedTuple):
    """The constant part of a serial chain's rigid-body dynamics (see the module docstring).

    Attributes:
        joints: (m,) names of the movable joints, base outwards (θ's order).
        kinds: (m,) ``"revolute"`` or ``"prismatic"``.
        tree: (m, 4, 4) X_k, the pose of joint k's frame in body k-1's frame at θ_k = 0 [m].
        axes: (m, 3) unit joint axes a_k in the joint frames.
        mass: (m,) body masses m_k [kg] (fused links included).
        com: (m, 3) centres of mass c_k in the body frames [m].
        inertia: (m, 3, 3) rotational inertias about the centres of mass, body frame [kg m²].
        limits: (m, 2) joint limits (lower, upper) [rad or m]; ±inf where the URDF gives none.
        tip: The last link of the chain (the end of its fixed links, where there is one).
        name: The robot's name.
    """

    joints: tuple[str, ...]
    kinds: tuple[str, ...]
    tree: torch.Tensor
    axes: torch.Tensor
    mass: torch.Tensor
    com: torch.Tensor
    inertia: torch.Tensor
    limits: torch.Tensor
    tip: str
    name: str

    @property
    def n_joints(self) -> int:
        """m, the number of movable joints."""
        return len(self.joints)


def _floats(node: ET.Element | None, key: str, default: str, where: str) -> list[float]:
    text = default if node is None else node.get(key, default)
    try:
        values = [float(v) for v in text.split()]
    except ValueError:
        raise ArmError(f"{where}: {key}={text!r} is not a list of numbers") from None
    if not all(math.isfinite(v) for v in values):
        raise ArmError(f"{where}: {key}={text!r} is not finite")
    return values


def _pose(node: ET.Element | None, where: str) -> torch.Tensor:
    """A URDF ``<origin xyz rpy>`` as a float64 (4, 4) transform (identity when absent)."""
    xyz = _floats(node, "xyz", "0 0 0", where)
    rpy = _floats(node, "rpy", "0 0 0", where)
    if len(xyz) != 3 or len(rpy) != 3:
        raise ArmError(f"{where}: origin needs three xyz and three rpy values")
    return _origin_matrix(xyz, rpy)


class _Inertial(NamedTuple):
    """Mass [kg], first moment m c [kg m] and inertia about the frame's origin [kg m²], one frame."""

    mass: float
    moment: torch.Tensor  # (3,)
    inertia: torch.Tensor  # (3, 3)

    def moved(self, pose: torch.Tensor) -> _Inertial:
        """The same inertial expressed in the frame in which ``pose`` places this one's frame."""
        rot, shift = pose[:3, :3], pose[:3, 3]
        c_moment = rot @ self.moment  # first moment, rotated
        inertia = rot @ self.inertia @ rot.T
        # about the new origin: Σ m [r + p]×ᵀ[r + p]× = I + m(|p|²1 − ppᵀ) + cross terms in m c
        cross = torch.dot(shift, c_moment) * torch.eye(3, dtype=F64)
        cross = 2 * cross - torch.outer(shift, c_moment) - torch.outer(c_moment, shift)
        outer = self.mass * (
            torch.dot(shift, shift) * torch.eye(3, dtype=F64) - torch.outer(shift, shift)
        )
        return _Inertial(self.mass, c_moment + self.mass * shift, inertia + outer + cross)

    def __add__(self, other: _Inertial) -> _Inertial:  # type: ignore[override]
        return _Inertial(
            self.mass + other.mass, self.moment + other.moment, self.inertia + other.inertia
        )


def _inertial(link: ET.Element, where: str) -> _Inertial:
    """A link's inertial about its own frame's origin (zero when the URDF gives none)."""
    node = link.find("inertial")
    if node is None:
        return _Inertial(0.0, torch.zeros(3, dtype=F64), torch.zeros(3, 3, dtype=F64))
    mass = _floats(node.find("mass"), "value", "0", where)[0]
    tensor = node.find("inertia")
    keys = ("ixx", "ixy", "ixz", "iyy", "iyz", "izz")
    xx, xy, xz, yy, yz, zz = (_floats(tensor, k, "0", where)[0] for k in keys)
    about_com = torch.tensor([[xx, xy, xz], [xy, yy, yz], [xz, yz, zz]], dtype=F64)
    if mass < 0:
        raise ArmError(f"{where}: mass must be >= 0, got {mass!r}")
    principal = torch.linalg.eigvalsh(about_com)
    if float(principal[0]) < -1e-12 * max(1.0, float(principal[-1])):
        raise ArmError(f"{where}: the inertia tensor is not positive semi-definite")
    frame = _pose(node.find("origin"), where)
    com_frame = _Inertial(mass, torch.zeros(3, dtype=F64), about_com)
    return com_frame.moved(frame)


def read_chain_model(urdf: str | Path, base: Path | None = None) -> ChainModel:
    """Read a serial chain's joint frames and inertials from a URDF file.

    Args:
        urdf: A path, a path relative to ``base``, or the name of a URDF bundled with vanet.
        base: Directory for relative paths.

    Returns:
        The chain's model, float64.

    Raises:
        ArmError: The file is missing or malformed, has a joint type other than revolute,
            continuous, prismatic or fixed, a negative mass or inertia, or its movable joints do
            not form one serial chain from the root.
    """
    path = _resolve(urdf, base)
    return parse_chain_model(path.read_bytes(), str(path))


def parse_chain_model(text: str | bytes, path: str = "urdf") -> ChainModel:
    """Parse a serial chain's joint frames and inertials from URDF text.

    Args:
        text: The URDF.
        path: Where it came from, for messages.

    Returns:
        The chain's model, float64.

    Raises:
        ArmError: As :func:`read_chain_model`.
    """
    try:
        robot = ET.fromstring(text)
    except ET.ParseError as exc:
        raise ArmError(f"{path}: not valid XML ({exc})") from None
    links, children, root = _tree(robot, path)
    names: list[str] = []
    kinds: list[str] = []
    tree: list[torch.Tensor] = []
    axes: list[list[float]] = []
    limits: list[list[float]] = []
    inertials: list[_Inertial] = []
    body_link = root
    while True:
        total, movable, tip = _body(body_link, links, children, path)
        if names:  # the base's links (body 0) are fixed to the world and do not count
            inertials.append(total)
        if not movable:
            break
        if len(movable) > 1:
            which = ", ".join(repr(j.get("name")) for j, _ in movable)
            raise ArmError(f"{path}: not a serial chain, body of {body_link!r} carries {which}")
        joint, child_pose = movable[0]
        where = f"{path}: joint {joint.get('name')!r}"
        body_link = _child(joint)
        axis = _floats(joint.find("axis"), "xyz", "1 0 0", where)
        norm = math.sqrt(sum(a * a for a in axis))
        if len(axis) != 3 or norm == 0:
            raise ArmError(f"{where}: axis must be three numbers, not all zero")
        limit = joint.find("limit")
        if joint.get("type") == "continuous" or limit is None:
            lo, hi = -math.inf, math.inf
        else:
            lo = _floats(limit, "lower", "0", where)[0]
            hi = _floats(limit, "upper", "0", where)[0]
        names.append(joint.get("name", ""))
        kinds.append(KINDS[joint.get("type", "")])
        tree.append(child_pose)
        axes.append([a / norm for a in axis])
        limits.append([lo, hi])
    if not names:
        raise ArmError(f"{path}: the robot has no revolute or prismatic joint")
    mass = torch.tensor([part.mass for part in inertials], dtype=F64)
    moment = torch.stack([part.moment for part in inertials])
    com = moment / mass.clamp_min(torch.finfo(F64).tiny)[:, None]
    about_origin = torch.stack([part.inertia for part in inertials])
    eye = torch.eye(3, dtype=F64)
    shift = (com * com).sum(-1)[:, None, None] * eye - com[:, :, None] * com[:, None, :]
    return ChainModel(
        joints=tuple(names),
        kinds=tuple(kinds),
        tree=torch.stack(tree),
        axes=torch.tensor(axes, dtype=F64),
        mass=mass,
        com=com,
        inertia=about_origin - mass[:, None, None] * shift,  # parallel-axis theorem, back to c
        limits=torch.tensor(limits, dtype=F64),
        tip=tip,
        name=robot.get("name", Path(path).stem),
    )


def _child(joint: ET.Element) -> str:
    """The child link's name of a joint that :func:`_tree` checked."""
    return str(joint.find("child").get("link"))  # type: ignore[union-attr]


def _tree(
    robot: ET.Element, path: str
) -> tuple[dict[str, ET.Element], dict[str, list[ET.Element]], str]:
    """Links by name, the joints leaving each link, and the root link; checked."""
    links: dict[str, ET.Element] = {}
    for link in robot.iter("link"):
        name = link.get("name")
        if not name or name in links:
            raise ArmError(f"{path}: every link needs a unique name, got {name!r}")
        links[name] = link
    children: dict[str, list[ET.Element]] = {name: [] for name in links}
    parent_of: dict[str, str] = {}
    for joint in robot.iter("joint"):
        where = f"{path}: joint {joint.get('name')!r}"
        parent, child = joint.find("parent"), joint.find("child")
        p = None if parent is None else parent.get("link")
        c = None if child is None else child.get("link")
        if p is None or c is None or p not in links or c not in links:
            raise ArmError(f"{where}: links {p!r} and {c!r} must both be defined")
        if c in parent_of:
            raise ArmError(f"{where}: link {c!r} has two parents")
        kind = joint.get("type", "")
        if kind not in KINDS and kind != "fixed":
            raise ArmError(f"{where}: joint type {kind!r} is not revolute, prismatic or fixed")
        children[p].append(joint)
        parent_of[c] = p
    roots = [name for name in links if name not in parent_of]
    if len(roots) != 1:
        raise ArmError(f"{path}: a robot needs exactly one root link, found {roots}")
    return links, children, roots[0]


def _body(
    link: str, links: dict[str, ET.Element], children: dict[str, list[ET.Element]], path: str
) -> tuple[_Inertial, list[tuple[ET.Element, torch.Tensor]], str]:
    """One body: ``link`` and the links fixed to it, fused.

    Returns:
        The fused inertial in ``link``'s frame, the movable joints leaving the body with their
        poses in that frame, and the last link reached (the chain's tip, for the last body).
    """
    pending = [(link, torch.eye(4, dtype=F64))]
    total = _Inertial(0.0, torch.zeros(3, dtype=F64), torch.zeros(3, 3, dtype=F64))
    movable, tip = [], link
    while pending:
        name, pose = pending.pop()
        tip = name
        total = total + _inertial(links[name], f"{path}: link {name!r}").moved(pose)
        for joint in children[name]:
            child_pose = pose @ _pose(joint.find("origin"), f"{path}: joint {joint.get('name')!r}")
            if joint.get("type") == "fixed":
                pending.append((_child(joint), child_pose))
            else:
                movable.append((joint, child_pose))
    return total, movable, tip
