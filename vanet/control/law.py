"""The control law of Sec. IV (eqs. (31)-(43)): the subsystems' torques, the multiplier, the loop.

Each subsystem i owns one virtual arm and computes, from its own virtual end-point only,

.. math::  δ^i = J_v^{iT} W^i (X_v^{i*} − X_v^i)                          (33)
           τ^i = δ^i − μ ∂Q/∂θ − B^i θ̇ + G^i(θ),   G^i = G / n            (32)

and the arm receives τ = Σ_i τ^i (31). The multiplier μ = γ(q) = γ_max / (1 + e^{−q}) (40)-(41) is
common to all subsystems; its state q follows

.. math::  q̇ = −a(q) |δ| / (Q(θ) γ'(q)),   δ = Σ_i δ^i,                 (42)

with a(q) = α (the law as printed) or a(q) = α γ'(q) (the paper's setting in Sec. IV-D.2,
``α = 10^{-7} γ'(q)``, which gives q̇ = −α |δ| / Q). Because γ' > 0 — (42)'s "γ' < 0" is a misprint,
the sigmoid (41) is increasing — q̇ <= 0 and μ decreases. The energy H = K + E + n μ Q (34)-(36)
(plus what the joint stops store, :class:`vanet.dynamics.planar_dynamics.JointStops`) then obeys
Ḣ = −θ̇ᵀ B θ̇ − n a(q) |δ| <= 0 (43); the derivation and the paper's sign slips are in
``docs/control.md``. :meth:`Controller.rhs` is the right-hand side of the state y = (θ, θ̇, q, D) that
:func:`vanet.control.simulate` integrates.

**Batches.** Every gain may carry a leading batch axis (targets (B, n, l), weights (B, n, l),
damping (B, n, m), γ_max and α (B,), the potential's θ(0) (B, m)): row b of a state is then run b,
with its own goal, gains and μ settings; :meth:`Controller.select` takes a subset of the runs.
Unbatched gains are shared by every row.
"""

from __future__ import annotations

import dataclasses
from typing import Any, NamedTuple, Protocol

import torch

from vanet.control.potentials import Potential
from vanet.dynamics.planar_dynamics import JointStops
from vanet.errors import ArgumentError, VanetError
from vanet.integrators import jacobian_by_differences


def batch_size(*values: torch.Tensor | float, ndim: tuple[int, ...]) -> int | None:
    """The common leading batch size of the batched ``values`` (None if none is batched).

    ``values[i]`` is batched when it is a tensor of ``ndim[i] + 1`` dimensions.
    """
    sizes = {
        v.shape[0] for v, d in zip(values, ndim) if isinstance(v, torch.Tensor) and v.ndim == d + 1
    }
    if len(sizes) > 1:
        raise VanetError(f"batched gains disagree on the batch size: {sorted(sizes)}")
    return sizes.pop() if sizes else None


def take(value, rows: torch.Tensor, ndim: int):
    """``value[rows]`` if ``value`` is batched (``ndim + 1`` dimensions), else ``value``."""
    return value[rows] if isinstance(value, torch.Tensor) and value.ndim == ndim + 1 else value


# ----------------------------------------------------------------------------------------------
# A subsystem's own virtual arm: X_v^i and J_v^i


class VirtualKinematics(Protocol):
    """The subsystems' virtual arms: ``θ (B, m) -> (X_v (B, n, l), J_v (B, n, l, m))``.

    Row i is subsystem i's own virtual end-point X_v^i and Jacobian J_v^i, computed from its own
    virtual arm only: e.g. the bound :meth:`~vanet.networks.KinematicsNetwork.points_and_jacobian`
    of the subsystems' network (analytic for the exact kinematics of a planar arm). One whose
    ``plant`` is the controller's plant and that has ``at(frames)`` (the exact kinematics of a
    URDF chain, :class:`vanet.dynamics.chain_points.ChainPoints`) is given the plant's joint frames
    instead, so that they are computed once per state (:meth:`Controller.points_and_plant`).
    """

    def __call__(self, theta: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        """The virtual end-points and their Jacobians."""
        ...


# ----------------------------------------------------------------------------------------------
# The subsystems, the multiplier and the controller


class SubsystemOutput(NamedTuple):
    """What the subsystems compute at one state; row i (axis 1) is subsystem i.

    Attributes:
        points: (B, n, l) virtual end-points X_v^i [m].
        delta: (B, n, m) δ^i of (33) [N m].
        energy: (B, n) E^i = ½ (X^* − X)ᵀ W^i (X^* − X), the terms of (36) [J].
        torque: (B, n, m) τ^i of (32) [N m].
    """

    points: torch.Tensor
    delta: torch.Tensor
    energy: torch.Tensor
    torque: torch.Tensor


@dataclasses.dataclass(frozen=True)
class Subsystems:
    """The n subsystems of Sec. IV, side by side: row i is subsystem i, with its goal and gains.

    Every row is computed from that subsystem's own virtual arm, goal and gains only (row-wise
    operations), as if each ran on its own processor; they share θ, θ̇ and the common μ, ∂Q/∂θ, G.
    Targets, weights and damping may carry a leading batch axis (one set per run of a batch).

    Args:
        kinematics: Their virtual arms (row i: X_v^i and J_v^i).
        targets: (n, l) or (B, n, l) desired virtual end-points X_v^{i*} [m].
        weights: (n, l) or (B, n, l) diagonals of W^i [N/m].
        damping: (n, m) or (B, n, m) diagonals of B^i [N m s/rad].
        gravity_shares: (n,) the fraction of G(θ) each compensates (G^i = share · G), summing to 1.
    """

    kinematics: VirtualKinematics
    targets: torch.Tensor
    weights: torch.Tensor
    damping: torch.Tensor
    gravity_shares: torch.Tensor

    def __post_init__(self) -> None:
        n = self.targets.shape[-2]
        if n == 0:
            raise VanetError("the controller needs at least one subsystem")
        if not (
            self.weights.shape[-2] == self.damping.shape[-2] == self.gravity_shares.shape[0] == n
        ):
            raise VanetError(
                "targets, weights, damping and gravity shares need one row per subsystem"
            )
        share = float(self.gravity_shares.sum())
        if abs(share - 1.0) > 1e-12:
            raise VanetError(f"gravity shares must sum to 1 (Σ G^i = G), got {share}")
        _ = self.batch  # the batched gains agree on the batch size

    @property
    def n(self) -> int:
        """n, the number of subsystems."""
        return self.targets.shape[-2]

    @property
    def batch(self) -> int | None:
        """B if some gain is batched, else None."""
        return batch_size(self.targets, self.weights, self.damping, ndim=(2, 2, 2))

    def select(self, rows: torch.Tensor) -> Subsystems:
        """The subsystems of the runs ``rows`` (k,) of a batch (shared gains stay shared)."""
        return dataclasses.replace(
            self,
            targets=take(self.targets, rows, 2),
            weights=take(self.weights, rows, 2),
            damping=take(self.damping, rows, 2),
        )

    def evaluate(
        self,
        theta: torch.Tensor,
        dtheta: torch.Tensor,
        mu: torch.Tensor,
        grad_q: torch.Tensor,
        gravity: torch.Tensor,
        points: tuple[torch.Tensor, torch.Tensor] | None = None,
    ) -> SubsystemOutput:
        """δ^i (33) and τ^i (32) of every subsystem from its own virtual arm.

        Args:
            theta: (B, m) joint angles [rad].
            dtheta: (B, m) joint velocities [rad/s].
            mu: (B,) the common multiplier μ.
            grad_q: (B, m) ∂Q/∂θ of the common potential.
            gravity: (B, m) G(θ), of which each subsystem compensates its share.
            points: ``kinematics(theta)`` if the caller has it (X_v (B, n, l), J_v (B, n, l, m)).
        """
        x, jac = self.kinematics(theta) if points is None else points  # (B, n, l), (B, n, l, m)
        err = self.targets.to(x) - x
        force = self.weights.to(x) * err
        delta = (jac.mT @ force[..., None])[..., 0]  # (B, n, m)
        energy = 0.5 * (err * force).sum(-1)
        torque = (
            delta
            - (mu[:, None] * grad_q)[:, None]
            - self.damping.to(x) * dtheta[:, None]
            + self.gravity_shares.to(x)[:, None] * gravity[:, None]
        )  # (B, n, m)
        return SubsystemOutput(x, delta, energy, torque)


@dataclasses.dataclass(frozen=True)
class Multiplier:
    """μ = γ(q) = γ_max / (1 + e^{−q}) (40)-(41) and the law (42) of its state q.

    Args:
        gamma_max: γ_max > 0, or (B,) one per run of a batch.
        alpha: α >= 0 of (42), or (B,).
        scaled: If True, the paper's setting of Sec. IV-D.2, α → α γ'(q), so q̇ = −α |δ| / Q;
            if False, (42) with a constant α (singular as μ → 0, see ``docs/control.md``).
    """

    gamma_max: float | torch.Tensor = 50.0
    alpha: float | torch.Tensor = 1e-7
    scaled: bool = True

    def __post_init__(self) -> None:
        if not bool(torch.as_tensor(self.gamma_max > 0).all()):
            reason = f"must be > 0, got {self.gamma_max}"
            raise ArgumentError(f"the multiplier's gamma_max {reason}", "gamma_max", reason)
        if not bool(torch.as_tensor(self.alpha >= 0).all()):
            reason = f"must be >= 0, got {self.alpha}"
            raise ArgumentError(f"the multiplier's alpha {reason}", "alpha", reason)
        _ = self.batch  # the batched settings agree on the batch size

    @property
    def batch(self) -> int | None:
        """B if γ_max or α is batched, else None."""
        return batch_size(self.gamma_max, self.alpha, ndim=(0, 0))

    def select(self, rows: torch.Tensor) -> Multiplier:
        """The multiplier of the runs ``rows`` of a batch."""
        return Multiplier(take(self.gamma_max, rows, 0), take(self.alpha, rows, 0), self.scaled)

    def mu(self, q: torch.Tensor) -> torch.Tensor:
        """γ(q) (41)."""
        return self.gamma_max * torch.sigmoid(q)

    def slope(self, q: torch.Tensor) -> torch.Tensor:
        """γ'(q) = γ_max σ(q) (1 − σ(q)) > 0."""
        s = torch.sigmoid(q)
        return self.gamma_max * s * (1 - s)

    def rates(
        self,
        q: torch.Tensor,
        delta_norm: torch.Tensor,
        potential: torch.Tensor,
        mu: torch.Tensor | None = None,
    ) -> tuple[torch.Tensor, torch.Tensor]:
        """q̇ = −a(q) |δ| / (Q γ'(q)) (42) and μ̇ = γ'(q) q̇ = −a(q) |δ| / Q, both <= 0.

        Args:
            q: (B,) state.
            delta_norm: (B,) |δ| [N m].
            potential: (B,) Q(θ) > 0.
            mu: (B,) γ(q) if already known (then γ' = μ (1 − μ/γ_max)).
        """
        slope = self.slope(q) if mu is None else mu * (1 - mu / self.gamma_max)
        if self.scaled:  # a = α γ'(q)
            dq = -self.alpha * delta_norm / potential
            return dq, slope * dq
        dmu = -self.alpha * delta_norm / potential  # a = α
        return dmu / slope, dmu


class ControlState(NamedTuple):
    """Everything the controller and plant give at one state (batched over B).

    Attributes:
        points: (B, n, l) virtual end-points X_v [m].
        delta_i: (B, n, m) δ^i per subsystem (33).
        tau_i: (B, n, m) τ^i per subsystem (32) [N m].
        tau: (B, m) τ = Σ τ^i (31).
        delta: (B, m) δ = Σ δ^i.
        mu: (B,) μ = γ(q).
        potential: (B,) Q(θ).
        kinetic: (B,) K (35) [J].
        stops: (B,) energy stored in the joint stops U [J] (0 within the limits).
        error: (B,) E (36) [J].
        energy: (B,) H = K + U + E + n μ Q (34) [J].
        ddtheta: (B, m) θ̈ from (27) [rad/s²].
        dq: (B,) q̇ (42).
        dissipation: (B,) −Ḣ = θ̇ᵀBθ̇ − n Q γ'(q) q̇ (39), plus what the stops absorb [W].
    """

    points: torch.Tensor
    delta_i: torch.Tensor
    tau_i: torch.Tensor
    tau: torch.Tensor
    delta: torch.Tensor
    mu: torch.Tensor
    potential: torch.Tensor
    kinetic: torch.Tensor
    stops: torch.Tensor
    error: torch.Tensor
    energy: torch.Tensor
    ddtheta: torch.Tensor
    dq: torch.Tensor
    dissipation: torch.Tensor


class Plant(Protocol):
    """The plant (27) as the controller uses it.

    :class:`vanet.dynamics.planar_dynamics.PlanarDynamics` or :class:`vanet.dynamics.chain_dynamics.ChainDynamics`.
    """

    arm: Any
    stops: JointStops | None

    @property
    def n_joints(self) -> int:
        """The number of joints m."""
        ...

    def terms(
        self, theta: torch.Tensor, dtheta: torch.Tensor
    ) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor]:
        """M (B, m, m), h (B, m) and G (B, m)."""
        ...

    def inertia_and_coriolis(
        self, theta: torch.Tensor, dtheta: torch.Tensor
    ) -> tuple[torch.Tensor, torch.Tensor]:
        """M (B, m, m) and h (B, m), without G (what the right-hand side needs)."""
        ...


class Controller:
    """The closed loop of Sec. IV: n subsystems' torques (31)-(33) on the plant (27).

    Args:
        dynamics: The plant.
        subsystems: The n subsystems.
        potential: The common potential Q.
        multiplier: The law of μ = γ(q).
    """

    def __init__(
        self,
        dynamics: Plant,
        subsystems: Subsystems,
        potential: Potential,
        multiplier: Multiplier,
    ):
        self.dynamics = dynamics
        self.subsystems = subsystems
        self.potential = potential
        self.multiplier = multiplier
        self.batch = batch_size(
            subsystems.targets,
            multiplier.gamma_max,
            multiplier.alpha,
            potential.theta0,
            subsystems.damping,
            ndim=(2, 0, 0, 1, 2),
        )
        self.damping = subsystems.damping.sum(-2)  # B = Σ B^i, (m,) or (B, m)
        #: The subsystems' points read the plant's joint frames (:class:`vanet.dynamics.chain_points.ChainPoints`).
        self.shares_frames = getattr(subsystems.kinematics, "plant", None) is dynamics
        self._repeated: dict[int, Controller] = {}

    @property
    def n(self) -> int:
        """n, the number of subsystems."""
        return self.subsystems.n

    def select(self, rows: torch.Tensor) -> Controller:
        """The closed loop of the runs ``rows`` (k,) of a batch (itself if nothing is batched)."""
        if self.batch is None:
            return self
        return Controller(
            self.dynamics,
            self.subsystems.select(rows),
            self.potential.select(rows),
            self.multiplier.select(rows),
        )

    def split(self, y: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor]:
        """(θ, θ̇, q) from the state y = (θ, θ̇, q, D), (B, 2m + 2)."""
        m = self.dynamics.n_joints
        return y[:, :m], y[:, m : 2 * m], y[:, 2 * m]

    def points_and_plant(
        self, theta: torch.Tensor, dtheta: torch.Tensor, gravity: bool
    ) -> tuple[tuple[torch.Tensor, torch.Tensor], tuple[torch.Tensor, ...]]:
        """The subsystems' (X_v, J_v) and the plant's (M, h), with G if ``gravity``, at one state.

        When the subsystems' points read the plant's joint frames (:attr:`shares_frames`), the
        frames are computed once here and given to both; otherwise each computes its own.
        """
        dyn: Any = self.dynamics
        plant = dyn.terms if gravity else dyn.inertia_and_coriolis
        kin: Any = self.subsystems.kinematics
        if not self.shares_frames:
            return kin(theta), plant(theta, dtheta)
        frames = dyn.frames(theta)
        return kin.at(frames), plant(theta, dtheta, frames)

    def delta(
        self, theta: torch.Tensor, points: tuple[torch.Tensor, torch.Tensor] | None = None
    ) -> torch.Tensor:
        """δ = Σ_i δ^i = Σ_i J_v^iᵀ W^i (X_v^{i*} − X_v^i) (33): ``(B, m) -> (B, m)`` [N m].

        ``points``: the subsystems' ``kinematics(theta)``, if the caller has it.
        """
        subs = self.subsystems
        x, jac = subs.kinematics(theta) if points is None else points  # one call for all points
        force = subs.weights * (subs.targets - x)
        b, m = theta.shape  # Σ_i J_v^iᵀ F^i as one (1, n l) x (n l, m) product per row:
        return (force.reshape(b, 1, -1) @ jac.reshape(b, -1, m))[:, 0]

    def rhs(self, t: Any, y: torch.Tensor) -> torch.Tensor:
        """ẏ = (θ̇, θ̈, q̇, Ḋ) for the integrators: ``(B, 2m + 2) -> (B, 2m + 2)``.

        The plant receives τ = Σ_i τ^i = Σ δ^i − n μ ∂Q/∂θ − Σ B^i θ̇ + Σ G^i (31)-(32), summed over
        the subsystems in one pass (what :meth:`evaluate` reports row by row); ``t`` is unused.
        The shares of G sum to one (Σ G^i = G, checked to 1e-12), so the gravity compensation
        cancels the plant's G and θ̈ = M⁻¹(Σ δ^i − n μ ∂Q/∂θ − B θ̇ − h + τ_stops) (27): G is
        not evaluated here (it is in :meth:`evaluate`).
        """
        theta, dtheta, q = self.split(y)
        points, (mass, coriolis) = self.points_and_plant(theta, dtheta, gravity=False)
        delta = self.delta(theta, points)
        mult = self.multiplier
        mu = mult.mu(q)
        pot = self.potential.value(theta)
        friction = self.damping * dtheta  # B θ̇
        net = delta - friction - coriolis
        if not self.potential.constant:
            net = net - (self.n * mu)[:, None] * self.potential.gradient(theta)
        dq, dmu = mult.rates(q, torch.linalg.vector_norm(delta, dim=-1), pot, mu)
        # (39): Ḣ = −θ̇ᵀBθ̇ + n Q μ̇, and (42) makes n Q μ̇ = −n a |δ| <= 0
        dissipation = (friction * dtheta).sum(-1) - self.n * pot * dmu
        stops = self.dynamics.stops
        contact = None if stops is None else stops.evaluate(theta, dtheta)
        if contact is not None:
            net, dissipation = net + contact[0], dissipation + contact[2]
        ddtheta = torch.linalg.solve_ex(mass, net)[0]  # M is positive definite
        return torch.cat((dtheta, ddtheta, torch.stack((dq, dissipation), -1)), dim=-1)

    def jacobian(self, t: torch.Tensor, y: torch.Tensor, slope: torch.Tensor) -> torch.Tensor:
        """∂ẏ/∂y (B, d, d) at ``y`` (B, d) by forward differences, in one call of :meth:`rhs`."""
        d = y.shape[-1]
        if d not in self._repeated:  # each run's gains on its d perturbed rows
            rows = torch.arange(self.batch or 1).repeat_interleave(d)
            self._repeated[d] = self.select(rows)
        return jacobian_by_differences(self._repeated[d].rhs, t, y, slope)

    def evaluate(self, theta: torch.Tensor, dtheta: torch.Tensor, q: torch.Tensor) -> ControlState:
        """Torques, plant response and energy at ``(θ, θ̇, q)``: ``(B, m), (B, m), (B,)``."""
        dyn = self.dynamics
        mu = self.multiplier.mu(q)
        pot = self.potential.value(theta)
        points, (mass, coriolis, gravity) = self.points_and_plant(theta, dtheta, gravity=True)
        grad = self.potential.gradient(theta)
        subs = self.subsystems.evaluate(theta, dtheta, mu, grad, gravity, points)
        tau, delta = subs.torque.sum(1), subs.delta.sum(1)  # (31) and δ = Σ δ^i
        dq, dmu = self.multiplier.rates(q, torch.linalg.vector_norm(delta, dim=-1), pot, mu)
        dissipation = (self.damping * dtheta * dtheta).sum(-1) - self.n * pot * dmu
        net = tau - coriolis - gravity
        stored = torch.zeros_like(pot)
        contact = None if dyn.stops is None else dyn.stops.evaluate(theta, dtheta)
        if contact is not None:
            net, stored, dissipation = net + contact[0], contact[1], dissipation + contact[2]
        kinetic = 0.5 * (dtheta[:, None, :] @ mass @ dtheta[:, :, None])[:, 0, 0]
        error = subs.energy.sum(1)
        return ControlState(
            points=subs.points,
            delta_i=subs.delta,
            tau_i=subs.torque,
            tau=tau,
            delta=delta,
            mu=mu,
            potential=pot,
            kinetic=kinetic,
            stops=stored,
            error=error,
            energy=kinetic + stored + error + self.n * mu * pot,
            ddtheta=torch.linalg.solve(mass, net),
            dq=dq,
            dissipation=dissipation,
        )
