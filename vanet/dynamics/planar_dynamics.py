"""Rigid-body dynamics (27) of a planar serial arm and the stops at its joint limits.

The plant of Sec. IV is

.. math::  M(θ) θ̈ + h(θ, θ̇) + G(θ) = τ    (27)

for a planar chain of revolute joints with relative angles θ (as in :class:`~vanet.arms.PlanarArm`).
The paper used Appel's method; any correct formulation gives the same equations. Here they come from
the Lagrangian in the absolute link angles φ = T θ (T lower-triangular ones, φ_k = Σ_{j<=k} θ_j).
With r_{ki} the lever of link i's angle on the centre of mass of link k (l_i for i < k, c_k for
i = k, 0 beyond), the kinetic energy is ½ φ̇ᵀ (A ∘ cos(φ_i − φ_j)) φ̇ with the constant matrix

.. math::  A = Rᵀ diag(m) R + diag(I),   b = Rᵀ m,

and Lagrange's equations give, in φ and then in θ (τ_θ = Tᵀ τ_φ):

.. math::  M_φ = A ∘ cos(φ_i − φ_j),   h_{φ,i} = Σ_j A_{ij} sin(φ_i − φ_j) φ̇_j²,
           G_{φ,i} = g b_i cos φ_i,
           M = Tᵀ M_φ T,   h = Tᵀ h_φ,   G = Tᵀ G_φ.

M and h are built from the same A, so they cannot disagree: h is exactly the Christoffel term of M
(checked against autograd of M in ``tests/test_dynamics.py``), so θ̇ᵀ(Ṁ − 2C)θ̇ = 0. Gravity acts
along −y (vertical plane) with ``gravity`` = g [m/s²]; ``gravity = 0`` is the horizontal plane.
"""

from __future__ import annotations

import torch

from vanet.arms.planar import PlanarArm
from vanet.errors import ArmArgumentError, ArmError

#: Standard gravity [m/s²].
STANDARD_GRAVITY = 9.80665


class JointStops:
    """Mechanical stops at the joint limits: a stiff one-sided contact per joint.

    Beyond a limit, with penetration p (θ − θ_max above, θ − θ_min below), the stop pushes back with
    the Hunt-Crossley law τ_j = −(k p + c |p| θ̇_j), clipped so that it never pulls. The force is
    continuous at contact (an adaptive step does not collapse there), it stores U = ½ k Σ p² and it
    dissipates −(θ̇ᵀτ + U̇) >= 0 (c |p| θ̇² while pushing; k p θ̇ <= 0 once clipped), so it adds
    to the plant's energy without breaking any energy argument.

    Args:
        limits: (m, 2) joint limits (θ_min, θ_max) [rad].
        stiffness: k [N m/rad], > 0.
        damping: c [N m s/rad²], >= 0.
    """

    def __init__(self, limits: torch.Tensor, stiffness: float, damping: float):
        if not stiffness > 0:
            reason = f"must be > 0, got {stiffness}"
            raise ArmArgumentError(
                f"joint stops need stiffness > 0, got {stiffness}", "stiffness", reason
            )
        if not damping >= 0:
            reason = f"must be >= 0, got {damping}"
            raise ArmArgumentError(
                f"joint stops need damping >= 0, got {damping}", "damping", reason
            )
        self.lower, self.upper = limits[:, 0], limits[:, 1]
        self.stiffness, self.damping = float(stiffness), float(damping)

    def penetration(self, theta: torch.Tensor) -> torch.Tensor:
        """p: how far each joint is beyond its limit, signed (0 within): ``(B, m) -> (B, m)`` [rad]."""
        if self.lower.dtype != theta.dtype or self.lower.device != theta.device:
            self.lower, self.upper = self.lower.to(theta), self.upper.to(theta)
        return theta - theta.clamp(self.lower, self.upper)

    def evaluate(
        self, theta: torch.Tensor, dtheta: torch.Tensor
    ) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor] | None:
        """The stops' torque, stored energy and dissipation at a state; None within the limits.

        Returns:
            τ (B, m) [N m], U (B,) [J] and −(θ̇ᵀτ + U̇) (B,) [W], or None while every joint is
            within its limits.
        """
        p = self.penetration(theta)
        if not bool(p.any()):
            return None
        push = -(self.stiffness * p + self.damping * p.abs() * dtheta)
        torque = push * (push * p <= 0)  # a stop only pushes
        energy = 0.5 * self.stiffness * (p * p).sum(-1)
        dissipation = -((torque + self.stiffness * p) * dtheta).sum(-1)
        return torque, energy, dissipation


class PlanarDynamics:
    """M(θ), h(θ, θ̇) and G(θ) of (27) for a planar arm, from its links' parameters (Tables I, II).

    Args:
        arm: The arm; each link gives length l [m], mass [kg], centre of mass c [m] from its proximal
            joint and inertia I [kg m²] about the centre of mass.
        gravity: g [m/s²] along −y; 0 for an arm moving in the horizontal plane.
        stops: Mechanical stops at the joint limits (None: the joints turn freely).
        dtype: Floating type of the constants (float64 by default).
    """

    def __init__(
        self,
        arm: PlanarArm,
        gravity: float = 0.0,
        stops: JointStops | None = None,
        dtype: torch.dtype = torch.float64,
    ):
        if not isinstance(arm, PlanarArm):
            raise ArmError(f"dynamics need a planar arm (link masses and inertias), got {arm!r}")
        if not gravity >= 0:
            reason = f"must be >= 0 (it acts along -y), got {gravity}"
            raise ArmArgumentError(f"gravity {reason}", "gravity", reason)
        self.arm = arm
        self.gravity = float(gravity)
        self.stops = stops
        m = arm.n_joints
        length = torch.tensor([lk.length for lk in arm.links], dtype=dtype)
        com = torch.tensor([lk.com for lk in arm.links], dtype=dtype)
        mass = torch.tensor([lk.mass for lk in arm.links], dtype=dtype)
        inertia = torch.tensor([lk.inertia for lk in arm.links], dtype=dtype)
        k = torch.arange(m)
        lever = torch.where(k[:, None] > k[None, :], length[None, :], 0.0) + torch.diag(com)  # R
        self._a = lever.T @ (mass[:, None] * lever) + torch.diag(inertia)  # (m, m)
        self._gb = self.gravity * (lever.T @ mass)  # g b, (m,)
        self._t = torch.tril(torch.ones(m, m, dtype=dtype))  # φ = T θ
        self._cache: dict[tuple[torch.dtype, torch.device], tuple[torch.Tensor, ...]] = {}

    def _constants(self, like: torch.Tensor) -> tuple[torch.Tensor, ...]:
        """A, Tᵀ, T and g b in ``like``'s dtype and device (converted once)."""
        key = (like.dtype, like.device)
        if key not in self._cache:
            t = self._t.to(like)
            self._cache[key] = (self._a.to(like), t.T.contiguous(), t, self._gb.to(like))
        return self._cache[key]

    @property
    def n_joints(self) -> int:
        """m, the number of joints."""
        return self.arm.n_joints

    def _inertia(self, phi: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        """M = Tᵀ (A ∘ cos(φ_i − φ_j)) T and A ∘ sin(φ_i − φ_j), each (B, m, m)."""
        a, _, t, _ = self._constants(phi)
        b, m = phi.shape
        diff = phi[:, :, None] - phi[:, None, :]
        # Tᵀ X T as (X T)ᵀ T (X = A ∘ cos is symmetric): two (B m, m) x (m, m) products, which
        # are one matrix product each, where Tᵀ X would be B small ones.
        z = (a * diff.cos()).reshape(b * m, m) @ t
        return (z.view(b, m, m).mT.reshape(b * m, m) @ t).view(b, m, m), a * diff.sin()

    def _coriolis(self, a_sin: torch.Tensor, dtheta: torch.Tensor) -> torch.Tensor:
        dphi = torch.cumsum(dtheta, dim=-1)
        return (a_sin @ (dphi * dphi)[..., None])[..., 0] @ self._constants(dtheta)[2]  # Tᵀ h_φ

    def _gravity(self, phi: torch.Tensor) -> torch.Tensor:
        _, _, t, gb = self._constants(phi)
        return (gb * phi.cos()) @ t  # Tᵀ G_φ

    def mass_matrix(self, theta: torch.Tensor) -> torch.Tensor:
        """Inertia matrix M(θ), symmetric positive definite: ``(B, m) -> (B, m, m)`` [kg m²]."""
        return self._inertia(torch.cumsum(theta, dim=-1))[0]

    def coriolis(self, theta: torch.Tensor, dtheta: torch.Tensor) -> torch.Tensor:
        """Coriolis and centrifugal term h(θ, θ̇) = C(θ, θ̇) θ̇: ``(B, m), (B, m) -> (B, m)`` [N m]."""
        return self._coriolis(self._inertia(torch.cumsum(theta, dim=-1))[1], dtheta)

    def gravity_torque(self, theta: torch.Tensor) -> torch.Tensor:
        """Gravity term G(θ) = ∂U/∂θ: ``(B, m) -> (B, m)`` [N m] (zeros in the horizontal plane)."""
        return self._gravity(torch.cumsum(theta, dim=-1))

    def terms(
        self, theta: torch.Tensor, dtheta: torch.Tensor
    ) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor]:
        """(M, h, G) at once, sharing φ: ``(B, m, m), (B, m), (B, m)``."""
        phi = torch.cumsum(theta, dim=-1)
        mass, a_sin = self._inertia(phi)
        return mass, self._coriolis(a_sin, dtheta), self._gravity(phi)

    def inertia_and_coriolis(
        self, theta: torch.Tensor, dtheta: torch.Tensor
    ) -> tuple[torch.Tensor, torch.Tensor]:
        """(M, h) at once, sharing φ, without G: ``(B, m, m), (B, m)``."""
        mass, a_sin = self._inertia(torch.cumsum(theta, dim=-1))
        return mass, self._coriolis(a_sin, dtheta)

    def kinetic_energy(self, theta: torch.Tensor, dtheta: torch.Tensor) -> torch.Tensor:
        """K = ½ θ̇ᵀ M(θ) θ̇ (35): ``(B, m), (B, m) -> (B,)`` [J]."""
        return 0.5 * (dtheta[:, None, :] @ self.mass_matrix(theta) @ dtheta[:, :, None])[:, 0, 0]

    def potential_energy(self, theta: torch.Tensor) -> torch.Tensor:
        """Gravity's potential energy g Σ_k m_k y_k (zero at the base) plus the stops' U: ``(B,)`` [J]."""
        energy = torch.cumsum(theta, dim=-1).sin() @ self._constants(theta)[3]
        stops = None if self.stops is None else self.stops.evaluate(theta, torch.zeros_like(theta))
        return energy if stops is None else energy + stops[1]

    def acceleration(
        self, theta: torch.Tensor, dtheta: torch.Tensor, tau: torch.Tensor
    ) -> torch.Tensor:
        """θ̈ = M⁻¹ (τ + τ_stops − h − G), from (27): ``(B, m) x 3 -> (B, m)`` [rad/s²]."""
        mass, h, g = self.terms(theta, dtheta)
        stops = None if self.stops is None else self.stops.evaluate(theta, dtheta)
        if stops is not None:
            tau = tau + stops[0]
        return torch.linalg.solve_ex(mass, tau - h - g)[0]
