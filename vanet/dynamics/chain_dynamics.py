"""Rigid-body dynamics (27) of any serial chain from URDF, batched: CRBA and RNEA in the base frame.

The plant of Sec. IV, M(θ) θ̈ + h(θ, θ̇) + G(θ) = τ (27), for the chain of
:mod:`vanet.arms.chain_model` (m revolute or prismatic joints, fixed joints fused). The algorithms are
Featherstone's (*Rigid Body Dynamics Algorithms*, 2008, chapters 5 and 6): the composite-rigid-body
algorithm (CRBA) for M and the recursive Newton-Euler algorithm (RNEA) for h and G, written in
absolute coordinates: every spatial vector is expressed in the base frame at the base's origin.
Then, on a serial chain, each recursion over the joints is a cumulative sum over the bodies, and a
batch of B states costs a few large tensor operations (no Python loop over joints or samples;
only the poses take ⌈log₂ m⌉ batched products, :func:`vanet.arms.frames.chain_poses`).

Spatial vectors are (angular; linear), 6 components. Body k's pose ⁰T_k = (R_k, p_k) (4 × 4) is
the prefix product of :class:`~vanet.arms.chain_model.ChainModel`'s transforms. Joint k's axis S_k and
body k's spatial inertia I_k, both in base coordinates at the base's origin, are

.. math::
    S_k = (R_k s_ω;  p_k × R_k s_ω + R_k s_v),    S^b_k = (s_ω; s_v) = (a_k; 0) or (0; a_k),
    J_k = ⁰T_k J^b_k ⁰T_kᵀ,    J^b_k = [[Σ_k, m_k c_k], [m_k c_kᵀ, m_k]],  Σ_k = ½ tr(I^c_k) 1 − I^c_k + m_k c_k c_kᵀ,
    I_k = [[tr(Σ) 1 − Σ, [h]×], [[h]×ᵀ, m 1]]   from J_k = [[Σ, h], [hᵀ, m]],

with J the pseudo-inertia Σ_i m_i (r_i; 1)(r_i; 1)ᵀ of the body's mass points (it moves with the
4 × 4 pose, two small products per body instead of the 6 × 6 congruence ᵏX₀ᵀ I^b ᵏX₀), I^c_k the
URDF inertia about the centre of mass, [x]× the cross-product matrix; S (m, B, 6) [1 or m/rad] and
I (m, B, 6, 6) [kg m², kg m, kg]. Tensors are joint-major inside, so that products with per-joint
constants are m large matrix products rather than B·m tiny ones.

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
from vanet.arms.chain_model import ChainModel, parse_chain_model, read_chain_model
from vanet.arms.frames import chain_poses, motion_basis
from vanet.arms.planar import PlanarArm
from vanet.arms.urdf import planar_urdf
from vanet.dynamics.planar_dynamics import STANDARD_GRAVITY, JointStops
from vanet.errors import ArmError

F64 = torch.float64


#: [x]× = (x @ LEVI_CIVITA).unflatten(-1, (3, 3)): LEVI_CIVITA[k, 3 i + j] = −ε_ijk.
LEVI_CIVITA = torch.zeros(3, 9, dtype=F64)
for _i, _j, _k, _sign in ((1, 2, 0, 1), (2, 0, 1, 1), (0, 1, 2, 1)):
    LEVI_CIVITA[_k, 3 * _i + _j], LEVI_CIVITA[_k, 3 * _j + _i] = -_sign, _sign


def _pseudo_to_spatial() -> torch.Tensor:
    """The linear map from pseudo-inertia to spatial inertia, (16, 36).

    J = [[Σ, h], [hᵀ, m]] (Σ = Σ m_i r_i r_iᵀ) gives I = [[tr(Σ) 1 − Σ, [h]×], [[h]×ᵀ, m 1]] as
    ``I.flatten() = J.flatten() @ map``.
    """
    out = torch.zeros(4, 4, 6, 6, dtype=F64)
    eps = -LEVI_CIVITA.reshape(3, 3, 3).permute(1, 2, 0)  # ε_ijk
    for i in range(3):
        out[i, i, :3, :3] += torch.eye(3, dtype=F64)  # tr(Σ) 1
        out[3, 3, 3 + i, 3 + i] = 1.0  # m 1
        for j in range(3):
            out[i, j, i, j] -= 1.0  # − Σ
    for k in range(3):
        out[k, 3, :3, 3:] = -eps[:, :, k]  # [h]×_ij = −ε_ijk h_k
        out[k, 3, 3:, :3] = eps[:, :, k]  # ([h]×ᵀ)_ij = ε_ijk h_k
    return out.reshape(16, 36)


_PSEUDO_TO_SPATIAL = _pseudo_to_spatial()


def _suffix_sum(x: torch.Tensor) -> torch.Tensor:
    """Σ_{j >= k} x_j along dim 0 (the bodies): the composite of bodies k .. m."""
    return x.flip(0).cumsum(0).flip(0)


def _per_joint(x: torch.Tensor, const: torch.Tensor) -> torch.Tensor:
    """x_k @ C_k for each joint k as m large products: ``(m, B, r, s), (m, s, c) -> (m, B, r, c)``."""
    m, b, r, s = x.shape
    return (x.reshape(m, b * r, s) @ const).reshape(m, b, r, const.shape[-1])


def _cross_matrix(v: torch.Tensor, spread: torch.Tensor) -> torch.Tensor:
    """The motion cross-product matrix [v]× = [[ω×, 0], [u×, ω×]] of v = (ω; u): (..., 6, 6).

    So v ×_m w = [v]× w and v ×_f f = −[v]×ᵀ f (Featherstone's ×*); ``spread`` (6, 36) is the
    constant linear map from v to the entries.
    """
    return (v @ spread).unflatten(-1, (6, 6))


def constants_like(
    cache: dict[tuple[torch.dtype, torch.device], dict[str, torch.Tensor]],
    f64: dict[str, torch.Tensor],
    like: torch.Tensor,
) -> dict[str, torch.Tensor]:
    """``f64``'s tensors in ``like``'s dtype (floating ones) and device, converted once (``cache``)."""
    key = (like.dtype, like.device)
    if key not in cache:
        cache[key] = {
            k: v.to(like) if v.is_floating_point() else v.to(like.device) for k, v in f64.items()
        }
    return cache[key]


class ChainFrames(NamedTuple):
    """The chain's joint frames at one θ (batch B), base coordinates, joint-major.

    What the plant and the points on the chain (:class:`vanet.dynamics.chain_points.ChainPoints`) share:
    computed once per state by :meth:`ChainDynamics.frames`.

    Attributes:
        poses: (m, B, 4, 4) ⁰T_k = (R_k, p_k), body k's frame; p_k is joint k's origin [m].
        axes: (m, B, 6) S_k = (R_k s_ω; p_k × R_k s_ω + R_k s_v), joint k's motion axis; for a
            revolute joint its angular part is ω_k = R_k a_k, the joint's unit axis.
    """

    poses: torch.Tensor
    axes: torch.Tensor


class ChainDynamics:
    """M(θ), h(θ, θ̇) and G(θ) of (27) for any serial chain, batched (see the module docstring).

    The same interface as :class:`vanet.dynamics.planar_dynamics.PlanarDynamics`, which is its closed-form fast
    path on planar arms (the two agree to rounding, ``tests/test_chain_dynamics.py``).

    Args:
        model: The chain's joint frames and inertials (:func:`vanet.arms.chain_model.read_chain_model`).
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
        revolute = torch.tensor([k == "revolute" for k in model.kinds])
        rev, a = revolute.to(F64)[:, None], model.axes
        com, mass = model.com, model.mass
        trace = model.inertia.diagonal(dim1=-2, dim2=-1).sum(-1)[:, None, None]
        second = 0.5 * trace * torch.eye(3, dtype=F64) - model.inertia  # Σ_c = Σ m_i r rᵀ at c
        first = mass[:, None] * com
        pseudo = torch.zeros(m, 4, 4, dtype=F64)  # J^b_k = Σ m_i (r; 1)(r; 1)ᵀ in body k's frame
        pseudo[:, :3, :3] = second + first[:, :, None] * com[:, None, :]
        pseudo[:, :3, 3] = pseudo[:, 3, :3] = first
        pseudo[:, 3, 3] = mass
        spread = torch.zeros(6, 6, 6, dtype=F64)  # [v]×_ij = Σ_k spread_kij v_k
        spread[:3, :3, :3] = spread[:3, 3:, 3:] = LEVI_CIVITA.reshape(3, 3, 3)
        spread[3:, 3:, :3] = LEVI_CIVITA.reshape(3, 3, 3)
        spread = spread.reshape(6, 36)
        zero = torch.zeros(m, 1, 2, dtype=F64)
        self._f64 = {
            "tree": model.tree[:, None],  # (m, 1, 4, 4)
            "motion": motion_basis(model.tree, a, revolute),  # X_k (J_k − 1), (m, 3, 16)
            "axis": torch.cat((torch.stack((a * rev, a * (1 - rev)), -1), zero), 1),  # (m, 4, 2)
            "pseudo": pseudo,
            "spatial": _PSEUDO_TO_SPATIAL,
            "ag": torch.cat((torch.zeros(3, dtype=F64), -self.gravity)),  # (6,)
            "com": torch.cat((com, torch.ones(m, 1, dtype=F64)), -1) * mass[:, None],
            "spread": spread,
            "upper": torch.ones(m, m, dtype=torch.bool).triu(),
        }
        self._cache: dict[tuple[torch.dtype, torch.device], dict[str, torch.Tensor]] = {}
        self._constants(torch.empty(0, dtype=dtype))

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

        ``arm`` defaults to the URDF's :class:`~vanet.arms.chain.ChainArm` ending at the chain's tip;
        a chain with a prismatic joint, which ChainArm does not model, gets none (its dynamics are
        still computed; a controller needs an arm).
        """
        model = read_chain_model(urdf, base)
        if arm is None and "prismatic" not in model.kinds:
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
        return constants_like(self._cache, self._f64, like)

    def frames(self, theta: torch.Tensor) -> ChainFrames:
        """The joint frames ⁰T_k and axes S_k at θ (the module docstring's first block).

        Args:
            theta: (B, m) joint coordinates [rad or m].
        """
        if theta.ndim != 2 or theta.shape[-1] != self.n_joints:
            raise ArmError(f"theta must have shape (B, {self.n_joints}), got {tuple(theta.shape)}")
        c = self._constants(theta)
        poses = chain_poses(theta, c["tree"], c["motion"])  # ⁰T_k, (m, B, 4, 4)
        turned = _per_joint(poses, c["axis"])  # (R s_ω, R s_v), (m, B, 4, 2)
        z, pos = turned[..., :3, 0], poses[..., :3, 3]
        axes = torch.cat((z, torch.linalg.cross(pos, z) + turned[..., :3, 1]), -1)  # S_k
        return ChainFrames(poses, axes)

    def _inertia(self, frames: ChainFrames, c: dict[str, torch.Tensor]) -> torch.Tensor:
        """I_k in base coordinates from the poses: (m, B, 6, 6) (the module docstring)."""
        poses = frames.poses
        pseudo = _per_joint(poses, c["pseudo"]) @ poses.mT  # J_k = ⁰T_k J^b_k ⁰T_kᵀ
        return (pseudo.flatten(-2) @ c["spatial"]).unflatten(-1, (6, 6))

    def _given(
        self, theta: torch.Tensor, frames: ChainFrames | None
    ) -> tuple[ChainFrames, dict[str, torch.Tensor]]:
        """``frames`` (computed at ``theta`` by the caller) or the frames at ``theta``."""
        return self.frames(theta) if frames is None else frames, self._constants(theta)

    @staticmethod
    def _mass(
        axes: torch.Tensor, composite: torch.Tensor, c: dict[str, torch.Tensor]
    ) -> torch.Tensor:
        """CRBA from the composites: M_ij = S_iᵀ I^c_j S_j for i <= j, mirrored, (B, m, m)."""
        force = (composite @ axes[..., None])[..., 0]  # I^c_j S_j, (m, B, 6)
        product = axes.transpose(0, 1) @ force.permute(1, 2, 0)  # S_i · I^c_j S_j, (B, m, m)
        return torch.where(c["upper"], product, product.mT)  # kept for i <= j, mirrored

    @staticmethod
    def _gravity(
        axes: torch.Tensor, composite: torch.Tensor, c: dict[str, torch.Tensor]
    ) -> torch.Tensor:
        """G_i = S_iᵀ I^c_i a_g (the RNEA with θ̇ = 0 and the base accelerating at −g), (B, m)."""
        return (axes * (composite @ c["ag"])).sum(-1).T.contiguous()

    @staticmethod
    def _coriolis(
        axes: torch.Tensor, inertia: torch.Tensor, dtheta: torch.Tensor, c: dict[str, torch.Tensor]
    ) -> torch.Tensor:
        """RNEA with θ̈ = 0 and no gravity: h = Sᵀ Σ_{k>=i} (I a + v ×_f I v), (B, m)."""
        rate = axes * dtheta.T[..., None]  # S_j θ̇_j, (m, B, 6)
        vel = rate.cumsum(0)  # v_k
        cross = _cross_matrix(vel, c["spread"])  # [v_k]×, (m, B, 6, 6)
        acc = (cross @ rate[..., None]).cumsum(0)  # a_k = Σ_j v_j × S_j θ̇_j, (m, B, 6, 1)
        both = inertia @ torch.cat((vel[..., None], acc), -1)  # (I_k v_k, I_k a_k)
        force = both[..., 1] - (both[..., :1].mT @ cross)[..., 0, :]  # f_k = I a − [v]×ᵀ I v
        return (axes * _suffix_sum(force)).sum(-1).T.contiguous()

    def terms(
        self, theta: torch.Tensor, dtheta: torch.Tensor, frames: ChainFrames | None = None
    ) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor]:
        """(M, h, G) at once, sharing the poses: ``(B, m, m), (B, m), (B, m)`` [kg m², N m, N m].

        (kg m² and N m for revolute joints; kg and N in the rows and columns of prismatic ones.)
        ``frames``: :meth:`frames` at ``theta``, if the caller has them (they are not recomputed).
        """
        fr, c = self._given(theta, frames)
        inertia = self._inertia(fr, c)
        composite = _suffix_sum(inertia)
        mass, gravity = self._mass(fr.axes, composite, c), self._gravity(fr.axes, composite, c)
        return mass, self._coriolis(fr.axes, inertia, dtheta, c), gravity

    def inertia_and_coriolis(
        self, theta: torch.Tensor, dtheta: torch.Tensor, frames: ChainFrames | None = None
    ) -> tuple[torch.Tensor, torch.Tensor]:
        """(M, h) at once, sharing the poses, without G: ``(B, m, m), (B, m)`` (``frames``: as :meth:`terms`)."""
        fr, c = self._given(theta, frames)
        inertia = self._inertia(fr, c)
        mass = self._mass(fr.axes, _suffix_sum(inertia), c)
        return mass, self._coriolis(fr.axes, inertia, dtheta, c)

    def mass_matrix(self, theta: torch.Tensor) -> torch.Tensor:
        """Inertia matrix M(θ), symmetric positive definite: ``(B, m) -> (B, m, m)`` [kg m²]."""
        fr, c = self._given(theta, None)
        return self._mass(fr.axes, _suffix_sum(self._inertia(fr, c)), c)

    def coriolis(self, theta: torch.Tensor, dtheta: torch.Tensor) -> torch.Tensor:
        """Coriolis and centrifugal term h(θ, θ̇) = C(θ, θ̇) θ̇: ``(B, m), (B, m) -> (B, m)`` [N m]."""
        fr, c = self._given(theta, None)
        return self._coriolis(fr.axes, self._inertia(fr, c), dtheta, c)

    def gravity_torque(self, theta: torch.Tensor) -> torch.Tensor:
        """Gravity term G(θ) = ∂U/∂θ: ``(B, m) -> (B, m)`` [N m]."""
        fr, c = self._given(theta, None)
        return self._gravity(fr.axes, _suffix_sum(self._inertia(fr, c)), c)

    def kinetic_energy(self, theta: torch.Tensor, dtheta: torch.Tensor) -> torch.Tensor:
        """K = ½ θ̇ᵀ M(θ) θ̇ (35): ``(B, m), (B, m) -> (B,)`` [J]."""
        return 0.5 * (dtheta[:, None, :] @ self.mass_matrix(theta) @ dtheta[:, :, None])[:, 0, 0]

    def potential_energy(self, theta: torch.Tensor) -> torch.Tensor:
        """Gravity's U = −g · Σ_k m_k x_k (zero at the base origin) plus the stops' U: ``(B,)`` [J]."""
        fr, c = self._given(theta, None)
        first_moment = (fr.poses[..., :3, :] @ c["com"][:, None, :, None])[..., 0].sum(0)  # Σ m x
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
