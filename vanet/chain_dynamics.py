"""Rigid-body dynamics (27) of any serial chain from URDF, batched: CRBA and RNEA in the base frame.

The plant of Sec. IV, M(θ) θ̈ + h(θ, θ̇) + G(θ) = τ (27), for the chain of
:mod:`vanet.chain_model` (m revolute or prismatic joints, fixed joints fused). The algorithms are
Featherstone's (*Rigid Body Dynamics Algorithms*, 2008, chapters 5 and 6): the composite-rigid-body
algorithm (CRBA) for M and the recursive Newton-Euler algorithm (RNEA) for h and G, written in
absolute coordinates: every spatial vector is expressed in the base frame at the base's origin.
Then, on a serial chain, each recursion over the joints is a cumulative sum over the bodies, and a
batch of B states costs a few large tensor operations (no Python loop over joints or samples;
only the poses take ⌈log₂ m⌉ batched products).

Spatial vectors are (angular; linear), 6 components. Body k's pose ⁰T_k = (R_k, p_k) is the
prefix product of :class:`~vanet.chain_model.ChainModel`'s transforms. Joint k's axis S_k and body
k's spatial inertia I_k, both in base coordinates at the base's origin, are (ᵏX₀ the motion
transform from base to body coordinates, [x]× the cross-product matrix)

.. math::
    S_k = (R_k s_ω;  p_k × R_k s_ω + R_k s_v)            S^b_k = (s_ω; s_v) = (a_k; 0) or (0; a_k)
    I_k = ᵏX₀ᵀ I^b_k ᵏX₀,   ᵏX₀ = [[R_kᵀ, 0], [−R_kᵀ[p_k]×, R_kᵀ]],
    I^b_k = [[Ī_k, [m_k c_k]×], [[m_k c_k]×ᵀ, m_k 1]],   Ī_k = I_k^c + m_k [c_k]×ᵀ[c_k]×

with S (B, m, 6) [1 or m/rad] and I (B, m, 6, 6) [kg m², kg m, kg].

CRBA: the composite inertia of bodies k .. m is a suffix sum, and

.. math::  I^c_k = Σ_{j >= k} I_j,    M_ij = M_ji = S_iᵀ I^c_j S_j   (i <= j).

RNEA with θ̈ = 0 and no gravity (S_j is fixed in body j, so Ṡ_j = v_j ×_m S_j):

.. math::
    v_k = Σ_{j <= k} S_j θ̇_j,    a_k = Σ_{j <= k} v_j ×_m S_j θ̇_j,
    f_k = I_k a_k + v_k ×_f I_k v_k,    h_i = S_iᵀ Σ_{k >= i} f_k,

and gravity as the RNEA with θ̇ = 0 and the base accelerating at a_g = (0; −g), g the gravity
vector [m/s²]:

.. math::  G_i = S_iᵀ I^c_i a_g = ∂U/∂θ_i,    U = −g · Σ_k m_k (R_k c_k + p_k).

M and h come from the same I_k and S_k, and the RNEA is exact for the Lagrangian of the chain,
so h is the Christoffel term of M (``tests/test_chain_dynamics.py`` checks it by autograd, and
everything against pinocchio).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from pathlib import Path
from typing import Any, NamedTuple

import torch

from vanet.arms.chain import ChainArm
from vanet.arms.planar import PlanarArm
from vanet.arms.urdf import planar_urdf
from vanet.chain_model import ChainModel, parse_chain_model, read_chain_model
from vanet.dynamics import STANDARD_GRAVITY, JointStops
from vanet.errors import ArmError

F64 = torch.float64


def _skew(x: torch.Tensor) -> torch.Tensor:
    """[x]×, the cross-product matrix: ``(..., 3) -> (..., 3, 3)``."""
    zero = torch.zeros_like(x[..., 0])
    a, b, c = x.unbind(-1)
    return torch.stack((zero, -c, b, c, zero, -a, -b, a, zero), dim=-1).unflatten(-1, (3, 3))


def _suffix_sum(x: torch.Tensor) -> torch.Tensor:
    """Σ_{j >= k} x_j along dim 1 (the bodies): the composite of bodies k .. m."""
    return x.flip(1).cumsum(1).flip(1)


def _prefix_product(local: torch.Tensor) -> torch.Tensor:
    """⁰T_k = T_1 ⋯ T_k along dim 1 in ⌈log₂ m⌉ batched products (Hillis-Steele scan): (B, m, 4, 4)."""
    out, span = local, 1
    while span < out.shape[1]:
        out = torch.cat((out[:, :span], out[:, :-span] @ out[:, span:]), dim=1)
        span *= 2
    return out


def _cross_motion(v: torch.Tensor, w: torch.Tensor) -> torch.Tensor:
    """Motion cross product v ×_m w = (ω × w_ω; ω × w_v + u × w_ω) for v = (ω; u): ``(..., 6) x 2 -> (..., 6)``."""
    a = torch.linalg.cross(v[..., None, :3].expand(*v.shape[:-1], 2, 3), w.unflatten(-1, (2, 3)))
    return torch.cat((a[..., 0, :], a[..., 1, :] + torch.linalg.cross(v[..., 3:], w[..., :3])), -1)


def _cross_force(v: torch.Tensor, f: torch.Tensor) -> torch.Tensor:
    """Force cross product v ×_f f = (ω × n + u × f; ω × f) for v = (ω; u), f = (n; f): ``(..., 6) x 2 -> (..., 6)``."""
    a = torch.linalg.cross(v[..., None, :3].expand(*v.shape[:-1], 2, 3), f.unflatten(-1, (2, 3)))
    return torch.cat((a[..., 0, :] + torch.linalg.cross(v[..., 3:], f[..., 3:]), a[..., 1, :]), -1)


class _Kinematics(NamedTuple):
    """The chain at one θ, in base coordinates."""

    axes: torch.Tensor  # S_k, (B, m, 6)
    inertia: torch.Tensor  # I_k, (B, m, 6, 6)
    poses: torch.Tensor  # ⁰T_k, (B, m, 4, 4)


class ChainDynamics:
    """M(θ), h(θ, θ̇) and G(θ) of (27) for any serial chain, batched (see the module docstring).

    The same interface as :class:`vanet.dynamics.PlanarDynamics`, which is its closed-form fast
    path on planar arms (the two agree to rounding, ``tests/test_chain_dynamics.py``).

    Args:
        model: The chain's joint frames and inertials (:func:`vanet.chain_model.read_chain_model`).
        arm: The chain's kinematics (for the controller's points); None: no kinematics attached.
        gravity: (3,) the acceleration of gravity in the base frame [m/s²]; default −g₀ z.
        stops: Mechanical stops at the joint limits (None: the joints move freely).
        dtype: Floating type of the constants; inputs of another dtype or device get a copy.
    """

    def __init__(
        self,
        model: ChainModel,
        arm: Any = None,
        gravity: Sequence[float] = (0.0, 0.0, -STANDARD_GRAVITY),
        stops: JointStops | None = None,
        dtype: torch.dtype = F64,
    ):
        g = [float(x) for x in gravity]
        if len(g) != 3 or not all(math.isfinite(x) for x in g):
            raise ArmError(f"gravity must be three finite numbers [m/s^2], got {gravity!r}")
        self.model, self.arm, self.stops = model, arm, stops
        self.gravity = torch.tensor(g, dtype=F64)
        m = model.n_joints
        rev = torch.tensor([k == "revolute" for k in model.kinds], dtype=F64)[:, None]
        a = model.axes
        k1 = _skew(a) * rev[..., None]  # [a]× for revolute joints, (m, 3, 3)
        basis = torch.zeros(m, 3, 4, 4, dtype=F64)  # J_k = 1 + sin θ K + (1 − cos θ) K² + θ P
        basis[:, 0, :3, :3], basis[:, 1, :3, :3] = k1, k1 @ k1
        basis[:, 2, :3, 3] = a * (1 - rev)
        com, mass = model.com, model.mass
        bar = model.inertia + mass[:, None, None] * (_skew(com).mT @ _skew(com))
        hx = _skew(mass[:, None] * com)
        body = torch.cat(  # I^b_k, (m, 6, 6)
            (
                torch.cat((bar, hx), -1),
                torch.cat((hx.mT, mass[:, None, None] * torch.eye(3, dtype=F64)), -1),
            ),
            -2,
        )
        self._f64 = {
            "tree": model.tree,  # (m, 4, 4)
            "motion": model.tree[:, None] @ basis,  # X_k (J_k − 1), (m, 3, 4, 4)
            "axis": torch.stack((a * rev, a * (1 - rev)), -1),  # (s_ω, s_v) of S^b_k, (m, 3, 2)
            "body": body,
            "ag": torch.cat((torch.zeros(3, dtype=F64), -self.gravity)),  # (6,)
            "com": torch.cat((com, torch.ones(m, 1, dtype=F64)), -1) * mass[:, None],
        }
        self._cache: dict[tuple[torch.dtype, torch.device], dict[str, torch.Tensor]] = {
            (dtype, torch.device("cpu")): {k: v.to(dtype) for k, v in self._f64.items()}
        }

    @classmethod
    def from_urdf(
        cls,
        urdf: str | Path,
        arm: Any = None,
        gravity: Sequence[float] = (0.0, 0.0, -STANDARD_GRAVITY),
        stops: JointStops | None = None,
        base: Path | None = None,
        dtype: torch.dtype = F64,
    ) -> ChainDynamics:
        """The dynamics of a URDF (path, relative to ``base``, or a bundled asset's name).

        ``arm`` defaults to the URDF's :class:`~vanet.arms.chain.ChainArm` ending at the chain's tip.
        """
        model = read_chain_model(urdf, base)
        if arm is None:
            arm = ChainArm.from_urdf(urdf, end=model.tip, planar=False, base=base)
        return cls(model, arm, gravity, stops, dtype)

    @classmethod
    def planar(
        cls,
        arm: PlanarArm,
        gravity: float = 0.0,
        stops: JointStops | None = None,
        dtype: torch.dtype = F64,
    ) -> ChainDynamics:
        """The general algorithm on a planar arm: the arguments of :class:`PlanarDynamics`.

        The arm's URDF (:func:`vanet.arms.urdf.planar_urdf`) turns about z in the x-y plane, and
        gravity ``gravity`` = g [m/s²] acts along −y (the vertical plane); 0 is the horizontal one.
        """
        if not isinstance(arm, PlanarArm):
            raise ArmError(f"ChainDynamics.planar needs a planar arm, got {arm!r}")
        if gravity < 0:
            raise ArmError(f"gravity must be >= 0 (it acts along -y), got {gravity}")
        model = parse_chain_model(planar_urdf(arm.links, arm.name), arm.name)
        return cls(model, arm, (0.0, -float(gravity), 0.0), stops, dtype)

    @property
    def n_joints(self) -> int:
        """m, the number of joints."""
        return self.model.n_joints

    def _constants(self, like: torch.Tensor) -> dict[str, torch.Tensor]:
        key = (like.dtype, like.device)
        if key not in self._cache:
            self._cache[key] = {k: v.to(like) for k, v in self._f64.items()}
        return self._cache[key]

    def _kinematics(self, theta: torch.Tensor) -> tuple[_Kinematics, dict[str, torch.Tensor]]:
        """Poses, S_k and I_k at θ (the module docstring's first block)."""
        if theta.ndim != 2 or theta.shape[-1] != self.n_joints:
            raise ArmError(f"theta must have shape (B, {self.n_joints}), got {tuple(theta.shape)}")
        c = self._constants(theta)
        coef = torch.stack((theta.sin(), 1 - theta.cos(), theta), dim=-1)  # (B, m, 3)
        local = c["tree"] + torch.einsum("bmk,mkij->bmij", coef, c["motion"])  # X_k J_k(θ_k)
        poses = _prefix_product(local)  # ⁰T_k, (B, m, 4, 4)
        rot, pos = poses[..., :3, :3], poses[..., :3, 3]
        turned = rot @ c["axis"]  # (R s_ω, R s_v), (B, m, 3, 2)
        z = turned[..., 0]
        axes = torch.cat((z, torch.linalg.cross(pos, z) + turned[..., 1]), -1)  # S_k, (B, m, 6)
        rt = rot.mT
        zero = torch.zeros_like(rt)
        to_body = torch.cat(  # ᵏX_0 = [[Rᵀ, 0], [−Rᵀ[p]×, Rᵀ]], (B, m, 6, 6)
            (torch.cat((rt, zero), -1), torch.cat((-rt @ _skew(pos), rt), -1)), -2
        )
        inertia = to_body.mT @ c["body"] @ to_body  # I_k, (B, m, 6, 6)
        return _Kinematics(axes, inertia, poses), c

    @staticmethod
    def _mass(axes: torch.Tensor, composite: torch.Tensor) -> torch.Tensor:
        """CRBA: M_ij = S_iᵀ I^c_j S_j for i <= j, mirrored: (B, m, m)."""
        force = (composite @ axes[..., None])[..., 0]  # I^c_j S_j, (B, m, 6)
        upper = torch.triu(axes @ force.mT)  # S_i · I^c_j S_j, kept for i <= j
        return upper + torch.triu(upper, 1).mT

    @staticmethod
    def _coriolis(kin: _Kinematics, dtheta: torch.Tensor) -> torch.Tensor:
        """RNEA with θ̈ = 0 and no gravity: h = Sᵀ Σ_{k>=i} (I a + v ×_f I v), (B, m)."""
        rate = kin.axes * dtheta[..., None]  # S_j θ̇_j, (B, m, 6)
        vel = rate.cumsum(1)  # v_k
        acc = _cross_motion(vel, rate).cumsum(1)  # a_k
        momentum = (kin.inertia @ vel[..., None])[..., 0]
        force = (kin.inertia @ acc[..., None])[..., 0] + _cross_force(vel, momentum)  # f_k
        return (kin.axes * _suffix_sum(force)).sum(-1)

    @staticmethod
    def _gravity(axes: torch.Tensor, composite: torch.Tensor, c: dict) -> torch.Tensor:
        """RNEA with θ̇ = 0 and the base accelerating at −g: G_i = S_iᵀ I^c_i a_g, (B, m)."""
        return (axes * (composite @ c["ag"])).sum(-1)

    def terms(
        self, theta: torch.Tensor, dtheta: torch.Tensor
    ) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor]:
        """(M, h, G) at once, sharing the poses: ``(B, m, m), (B, m), (B, m)`` [kg m², N m, N m].

        (kg m² and N m for revolute joints; kg and N in the rows and columns of prismatic ones.)
        """
        kin, c = self._kinematics(theta)
        composite = _suffix_sum(kin.inertia)  # I^c_k
        return (
            self._mass(kin.axes, composite),
            self._coriolis(kin, dtheta),
            self._gravity(kin.axes, composite, c),
        )

    def mass_matrix(self, theta: torch.Tensor) -> torch.Tensor:
        """Inertia matrix M(θ), symmetric positive definite: ``(B, m) -> (B, m, m)`` [kg m²]."""
        kin, _ = self._kinematics(theta)
        return self._mass(kin.axes, _suffix_sum(kin.inertia))

    def coriolis(self, theta: torch.Tensor, dtheta: torch.Tensor) -> torch.Tensor:
        """Coriolis and centrifugal term h(θ, θ̇) = C(θ, θ̇) θ̇: ``(B, m), (B, m) -> (B, m)`` [N m]."""
        return self._coriolis(self._kinematics(theta)[0], dtheta)

    def gravity_torque(self, theta: torch.Tensor) -> torch.Tensor:
        """Gravity term G(θ) = ∂U/∂θ: ``(B, m) -> (B, m)`` [N m]."""
        kin, c = self._kinematics(theta)
        return self._gravity(kin.axes, _suffix_sum(kin.inertia), c)

    def kinetic_energy(self, theta: torch.Tensor, dtheta: torch.Tensor) -> torch.Tensor:
        """K = ½ θ̇ᵀ M(θ) θ̇ (35): ``(B, m), (B, m) -> (B,)`` [J]."""
        return 0.5 * (dtheta[:, None, :] @ self.mass_matrix(theta) @ dtheta[:, :, None])[:, 0, 0]

    def potential_energy(self, theta: torch.Tensor) -> torch.Tensor:
        """Gravity's U = −g · Σ_k m_k x_k (zero at the base origin) plus the stops' U: ``(B,)`` [J]."""
        kin, c = self._kinematics(theta)
        first_moment = (kin.poses[..., :3, :] @ c["com"][..., None])[..., 0].sum(1)  # Σ m x
        energy = first_moment @ c["ag"][3:]  # a_g's linear part is −g
        stops = None if self.stops is None else self.stops.evaluate(theta, torch.zeros_like(theta))
        return energy if stops is None else energy + stops[1]

    def acceleration(
        self, theta: torch.Tensor, dtheta: torch.Tensor, tau: torch.Tensor
    ) -> torch.Tensor:
        """θ̈ = M⁻¹ (τ + τ_stops − h − G), from (27), by Cholesky: ``(B, m) x 3 -> (B, m)`` [rad/s²]."""
        mass, h, g = self.terms(theta, dtheta)
        stops = None if self.stops is None else self.stops.evaluate(theta, dtheta)
        if stops is not None:
            tau = tau + stops[0]
        factor = torch.linalg.cholesky(mass)
        return torch.cholesky_solve((tau - h - g)[..., None], factor)[..., 0]

    def __repr__(self) -> str:
        return f"ChainDynamics(name={self.model.name!r}, joints={self.n_joints})"
