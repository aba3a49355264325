"""Distributed PTP control on the arm's dynamics (Sec. IV, eqs. (31)-(43)).

Each subsystem i owns one virtual arm and computes, from its own virtual end-point only,

.. math::  δ^i = J_v^{iT} W^i (X_v^{i*} − X_v^i)                          (33)
           τ^i = δ^i − μ ∂Q/∂θ − B^i θ̇ + G^i(θ),   G^i = G / n            (32)

and the arm receives τ = Σ_i τ^i (31). The multiplier μ = γ(q) = γ_max / (1 + e^{−q}) (40)-(41) is
common to all subsystems; its state q follows

.. math::  q̇ = −a(q) |δ| / (Q(θ) γ'(q)),   δ = Σ_i δ^i,                 (42)

with a(q) = α (the law as printed) or a(q) = α γ'(q) (the paper's setting in Sec. IV-D.2,
``α = 10^{-7} γ'(q)``, which gives q̇ = −α |δ| / Q). Because γ' > 0 — (42)'s "γ' < 0" is a misprint,
the sigmoid (41) is increasing — q̇ <= 0 and μ decreases. The energy H = K + E + n μ Q (34)-(36)
(plus what the joint stops store, :class:`vanet.dynamics.JointStops`) then obeys Ḣ = −θ̇ᵀ B θ̇ − n a(q) |δ| <= 0 (43); the derivation and the paper's sign slips are in
``docs/control.md``. The simulation integrates the state y = (θ, θ̇, q, D), where D is the energy
dissipated so far (Ḋ = −Ḣ as derived), so that H + D = H(0) checks the derivation along every run.
"""

from __future__ import annotations

import dataclasses
import math
import sys
from collections.abc import Sequence
from typing import Literal, NamedTuple, Protocol

import torch
from tqdm import tqdm

from vanet.arms.planar import PlanarArm
from vanet.config import SceneConfig, check_scene
from vanet.dynamics import INTEGRATORS, EmbeddedRK, Integrator, JointStops, PlanarDynamics
from vanet.errors import ConfigError, VanetError
from vanet.networks.base import KinematicsNetwork
from vanet.networks.exact import ExactNetwork
from vanet.potentials import POTENTIALS, Potential, joint_displacement, manipulability
from vanet.virtual import VirtualPoint

# ----------------------------------------------------------------------------------------------
# A subsystem's own virtual arm: X_v^i and J_v^i


class VirtualKinematics(Protocol):
    """The subsystems' virtual arms: ``θ (B, m) -> (X_v (B, n, l), J_v (B, n, l, m))``.

    Row i is subsystem i's own virtual end-point X_v^i and Jacobian J_v^i, computed from its own
    virtual arm only.
    """

    def __call__(self, theta: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        """The virtual end-points and their Jacobians."""
        ...


class ExactKinematics:
    """X_v^i and J_v^i from the arm's analytic kinematics (eqs. (20)/(21) and their Jacobian).

    One pass over the joint positions P: the point at fraction a of link k is X = P_{k-1} +
    a (P_k − P_{k-1}); column j <= k of J is X − P_{j-1} turned by 90 degrees, as in
    :meth:`PlanarArm.jacobian` (against which ``tests/test_control.py`` checks it).

    Args:
        arm: The actual arm.
        points: The subsystems' virtual end-points, one each.
    """

    def __init__(self, arm: PlanarArm, points: Sequence[VirtualPoint]):
        for p in points:
            if p.link > arm.n_joints:
                raise VanetError(f"point on link {p.link} is outside the {arm.n_joints}-link arm")
        self.arm = arm
        self.points = tuple(points)
        self._link = torch.tensor([p.link for p in points])  # (n,)
        self._at = torch.tensor([[p.at] for p in points], dtype=torch.float64)  # (n, 1)
        moved = torch.arange(arm.n_joints)[None, :] < self._link[:, None]  # joint j <= link k
        self._moved = moved.double()  # (n, m)

    def __call__(self, theta: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        """``(B, m) -> ((B, n, l), (B, n, l, m))``."""
        joints = self.arm.joint_positions(theta)  # (B, m + 1, 2)
        near, far = joints[:, self._link - 1], joints[:, self._link]  # (B, n, 2)
        x = near + self._at.to(theta) * (far - near)
        moved = self._moved.to(theta)
        lever = (x[:, :, None] - joints[:, None, :-1]) * moved[..., None]  # (B, n, m, 2)
        rows = [-lever[..., 1], lever[..., 0]]
        if self.arm.orientation:
            x = torch.cat((x, (theta[:, None] * moved).sum(-1, keepdim=True)), dim=-1)
            rows.append(moved.expand_as(rows[0]))
        return x, torch.stack(rows, dim=2)


class NetworkKinematics:
    """X_v^i from subsystem i's own network and J_v^i = ∂o^i/∂θ, its input gradient, by autograd.

    Args:
        networks: One network per subsystem, each holding that subsystem's point only (e.g.
            ``net.select([i])``).
    """

    def __init__(self, networks: Sequence[KinematicsNetwork]):
        for i, net in enumerate(networks):
            if net.n_points != 1:
                raise VanetError(f"subsystem {i}'s network holds {net.n_points} points, not 1")
        self.networks = tuple(networks)

    def __call__(self, theta: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        """``(B, m) -> ((B, n, l), (B, n, l, m))``; each row of each J is one backward pass."""
        points, jacobians = [], []
        with torch.inference_mode(False), torch.enable_grad():  # simulate runs in inference mode
            th = theta.clone().requires_grad_(True)
            for net in self.networks:
                x = net(th)[:, 0]  # (B, l)
                l = x.shape[1]
                rows = [
                    torch.autograd.grad(x[:, k].sum(), th, retain_graph=k + 1 < l)[0]
                    for k in range(l)
                ]
                points.append(x.detach())
                jacobians.append(torch.stack(rows, dim=1))
        return torch.stack(points, dim=1), torch.stack(jacobians, dim=1)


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

    Args:
        kinematics: Their virtual arms (row i: X_v^i and J_v^i).
        targets: (n, l) desired virtual end-points X_v^{i*} [m].
        weights: (n, l) diagonals of W^i [N/m].
        damping: (n, m) diagonals of B^i [N m s/rad].
        gravity_shares: (n,) the fraction of G(θ) each compensates (G^i = share · G), summing to 1.
    """

    kinematics: VirtualKinematics
    targets: torch.Tensor
    weights: torch.Tensor
    damping: torch.Tensor
    gravity_shares: torch.Tensor

    def __post_init__(self) -> None:
        n = self.targets.shape[0]
        if n == 0:
            raise VanetError("the controller needs at least one subsystem")
        if not (
            self.weights.shape[0] == self.damping.shape[0] == self.gravity_shares.shape[0] == n
        ):
            raise VanetError(
                "targets, weights, damping and gravity shares need one row per subsystem"
            )
        share = float(self.gravity_shares.sum())
        if abs(share - 1.0) > 1e-12:
            raise VanetError(f"gravity shares must sum to 1 (Σ G^i = G), got {share}")

    @property
    def n(self) -> int:
        """n, the number of subsystems."""
        return self.targets.shape[0]

    def evaluate(
        self,
        theta: torch.Tensor,
        dtheta: torch.Tensor,
        mu: torch.Tensor,
        grad_q: torch.Tensor,
        gravity: torch.Tensor,
    ) -> SubsystemOutput:
        """δ^i (33) and τ^i (32) of every subsystem from its own virtual arm.

        Args:
            theta: (B, m) joint angles [rad].
            dtheta: (B, m) joint velocities [rad/s].
            mu: (B,) the common multiplier μ.
            grad_q: (B, m) ∂Q/∂θ of the common potential.
            gravity: (B, m) G(θ), of which each subsystem compensates its share.
        """
        x, jac = self.kinematics(theta)  # (B, n, l), (B, n, l, m)
        err = self.targets.to(x) - x
        force = self.weights.to(x) * err
        delta = (jac.mT @ force[..., None])[..., 0]  # (B, n, m)
        energy = 0.5 * (err * force).sum(-1)
        torque = (
            delta
            - (mu[:, None] * grad_q)[:, None]
            - self.damping.to(x) * dtheta[:, None]
            + self.gravity_shares.to(x)[:, None] * gravity[:, None]
        )
        return SubsystemOutput(x, delta, energy, torque)


@dataclasses.dataclass(frozen=True)
class Multiplier:
    """μ = γ(q) = γ_max / (1 + e^{−q}) (40)-(41) and the law (42) of its state q.

    Args:
        gamma_max: γ_max > 0.
        alpha: α > 0 of (42).
        scaled: If True, the paper's setting of Sec. IV-D.2, α → α γ'(q), so q̇ = −α |δ| / Q;
            if False, (42) with a constant α (singular as μ → 0, see ``docs/control.md``).
    """

    gamma_max: float = 50.0
    alpha: float = 1e-7
    scaled: bool = True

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


class _Loop(NamedTuple):
    """The closed loop's quantities at one state (see :class:`ControlState` for their meaning)."""

    subsystems: SubsystemOutput
    mu: torch.Tensor
    potential: torch.Tensor
    mass: torch.Tensor
    tau: torch.Tensor
    delta: torch.Tensor
    net: torch.Tensor  # τ + τ_stops − h − G
    dq: torch.Tensor
    dissipation: torch.Tensor
    stored: torch.Tensor | None  # the stops' energy, None while no joint is beyond its limit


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
        dynamics: PlanarDynamics,
        subsystems: Subsystems,
        potential: Potential,
        multiplier: Multiplier,
    ):
        self.dynamics = dynamics
        self.subsystems = subsystems
        self.potential = potential
        self.multiplier = multiplier
        self.damping = subsystems.damping.sum(0)  # B = Σ B^i, (m,)

    @property
    def n(self) -> int:
        """n, the number of subsystems."""
        return self.subsystems.n

    def _loop(self, theta: torch.Tensor, dtheta: torch.Tensor, q: torch.Tensor) -> _Loop:
        """What both :meth:`evaluate` and :meth:`rhs` need."""
        dyn = self.dynamics
        mu = self.multiplier.mu(q)
        pot = self.potential.value(theta)
        mass, coriolis, gravity = dyn.terms(theta, dtheta)
        subs = self.subsystems.evaluate(theta, dtheta, mu, self.potential.gradient(theta), gravity)
        tau, delta = subs.torque.sum(1), subs.delta.sum(1)  # (31) and δ = Σ δ^i
        dq, dmu = self.multiplier.rates(q, torch.linalg.vector_norm(delta, dim=-1), pot, mu)
        # (39): Ḣ = −θ̇ᵀBθ̇ + n Q μ̇, and (42) makes n Q μ̇ = −n a |δ| <= 0
        dissipation = (self.damping.to(theta) * dtheta * dtheta).sum(-1) - self.n * pot * dmu
        net = tau - coriolis - gravity
        stored = None
        stops = None if dyn.stops is None else dyn.stops.evaluate(theta, dtheta)
        if stops is not None:
            net, stored, dissipation = net + stops[0], stops[1], dissipation + stops[2]
        return _Loop(subs, mu, pot, mass, tau, delta, net, dq, dissipation, stored)

    def evaluate(self, theta: torch.Tensor, dtheta: torch.Tensor, q: torch.Tensor) -> ControlState:
        """Torques, plant response and energy at ``(θ, θ̇, q)``: ``(B, m), (B, m), (B,)``."""
        lp = self._loop(theta, dtheta, q)
        stored = torch.zeros_like(lp.potential) if lp.stored is None else lp.stored
        kinetic = 0.5 * (dtheta[:, None, :] @ lp.mass @ dtheta[:, :, None])[:, 0, 0]
        error = lp.subsystems.energy.sum(1)
        return ControlState(
            points=lp.subsystems.points,
            delta_i=lp.subsystems.delta,
            tau_i=lp.subsystems.torque,
            tau=lp.tau,
            delta=lp.delta,
            mu=lp.mu,
            potential=lp.potential,
            kinetic=kinetic,
            stops=stored,
            error=error,
            energy=kinetic + stored + error + self.n * lp.mu * lp.potential,
            ddtheta=torch.linalg.solve(lp.mass, lp.net),
            dq=lp.dq,
            dissipation=lp.dissipation,
        )

    def split(self, y: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor]:
        """(θ, θ̇, q) from the state y = (θ, θ̇, q, D), (B, 2m + 2)."""
        m = self.dynamics.n_joints
        return y[:, :m], y[:, m : 2 * m], y[:, 2 * m]

    def rhs(self, t: float, y: torch.Tensor) -> torch.Tensor:
        """ẏ = (θ̇, θ̈, q̇, Ḋ) for the integrators."""
        theta, dtheta, q = self.split(y)
        lp = self._loop(theta, dtheta, q)
        ddtheta = torch.linalg.solve(lp.mass, lp.net)
        return torch.cat((dtheta, ddtheta, lp.dq[:, None], lp.dissipation[:, None]), dim=-1)


@dataclasses.dataclass(frozen=True)
class ControlResult:
    """A simulated run, sampled every ``record_dt`` (T samples).

    Attributes:
        t: (T,) time [s].
        theta: (T, m) joint angles [rad].
        dtheta: (T, m) joint velocities [rad/s].
        q: (T,) multiplier state.
        mu: (T,) μ = γ(q).
        tau: (T, m) total torque τ [N m].
        tau_i: (T, n, m) torque of each subsystem τ^i [N m].
        delta: (T, m) δ = Σ δ^i [N m].
        points: (T, n, l) virtual end-points [m].
        joints: (T, m + 1, 2) base, joints and end-effector [m] (for stick figures).
        targets: (n, l) desired virtual end-points [m].
        H: (T,) energy (34) [J]; K, U, E, Q: its parts (35), the stops' energy, (36) and the
            potential.
        dissipated: (T,) D(t) = ∫ (θ̇ᵀBθ̇ − n Q γ' q̇) dt [J]; H + D = H(0) by (39).
        displacement: (T,) ½ |θ(0) − θ|² (Fig. 13).
        manipulability: (T,) √det(J Jᵀ) of the end-effector (Fig. 13).
        status: ``rest`` (|θ̇|∞ and |δ| below the tolerances) or ``final_time``.
        steps: Integrator steps taken.
    """

    t: torch.Tensor
    theta: torch.Tensor
    dtheta: torch.Tensor
    q: torch.Tensor
    mu: torch.Tensor
    tau: torch.Tensor
    tau_i: torch.Tensor
    delta: torch.Tensor
    points: torch.Tensor
    joints: torch.Tensor
    targets: torch.Tensor
    H: torch.Tensor
    K: torch.Tensor
    U: torch.Tensor
    E: torch.Tensor
    Q: torch.Tensor
    dissipated: torch.Tensor
    displacement: torch.Tensor
    manipulability: torch.Tensor
    status: str
    steps: int

    def arrays(self) -> dict[str, torch.Tensor]:
        """The sampled arrays by name (what ``trajectory.npz`` holds)."""
        return {
            f.name: getattr(self, f.name)
            for f in dataclasses.fields(self)
            if isinstance(getattr(self, f.name), torch.Tensor)
        }


def simulate(
    controller: Controller,
    theta0: torch.Tensor,
    q0: float,
    integrator: Integrator,
    t_final: float,
    record_dt: float = 0.01,
    rest_velocity: float = 1e-4,
    rest_delta: float = 1e-4,
    dtheta0: torch.Tensor | None = None,
    progress: bool = False,
) -> ControlResult:
    """Integrate the closed loop from rest at ``theta0`` until ``t_final`` or rest.

    Args:
        controller: The closed loop.
        theta0: (m,) initial posture θ(0) [rad].
        q0: Initial multiplier state q(0).
        integrator: The ODE integrator (its ``dt`` is the first step).
        t_final: Final time [s].
        record_dt: Sampling interval of the result [s]: a sample is taken at the end of the first
            step at or past each multiple of it (steps are not cut to land on samples, only on
            ``t_final``), and rest is checked at every sample.
        rest_velocity: Rest when max |θ̇_j| < this [rad/s] ...
        rest_delta: ... and |δ| < this [N m].
        dtheta0: (m,) initial joint velocities [rad/s] (default zero).
        progress: Show a tqdm bar of simulated time on stderr.

    Returns:
        The sampled run.
    """
    dyn = controller.dynamics
    theta0 = theta0.reshape(1, -1).to(torch.float64)
    dtheta0 = torch.zeros_like(theta0) if dtheta0 is None else dtheta0.reshape(1, -1).to(theta0)
    y = torch.cat((theta0, dtheta0, theta0.new_tensor([[q0, 0.0]])), dim=-1)
    samples: list[tuple[float, torch.Tensor, ControlState]] = []
    t, dt, steps, status = 0.0, integrator.dt, 0, "final_time"
    bar = tqdm(
        total=t_final,
        file=sys.stderr,
        disable=not progress,
        leave=False,
        bar_format="{l_bar}{bar}| t = {n:.2f}/{total:.2f} s [{elapsed}<{remaining}]",
    )
    with torch.inference_mode(), bar:
        while True:
            state = controller.evaluate(*controller.split(y))
            samples.append((t, y, state))
            if not bool(torch.isfinite(y).all()):
                raise VanetError(f"the simulation diverged at t = {t:.6g} s (try a smaller dt)")
            bar.update(t - bar.n)
            at_rest = float(y[0, dyn.n_joints : 2 * dyn.n_joints].abs().max()) < rest_velocity
            if at_rest and float(torch.linalg.vector_norm(state.delta)) < rest_delta:
                status = "rest"
                break
            if t >= t_final * (1 - 1e-12):
                break
            t_sample = min(record_dt * (math.floor(t / record_dt + 1e-9) + 1), t_final)
            while t < t_sample * (1 - 1e-12):
                step = integrator.step(controller.rhs, t, y, min(dt, t_final - t))
                y, t, steps, dt = step.y, t + step.dt, steps + 1, step.dt_next
    return _result(controller, samples, theta0[0], status, steps)


def _result(controller, samples, theta0, status, steps) -> ControlResult:
    arm = controller.dynamics.arm
    ys = torch.cat([y for _, y, _ in samples])  # (T, 2m + 2)
    theta, dtheta, q = controller.split(ys)
    st = ControlState(*(torch.cat(parts) for parts in zip(*(s for _, _, s in samples))))
    return ControlResult(
        t=torch.tensor([t for t, _, _ in samples], dtype=torch.float64),
        theta=theta,
        dtheta=dtheta,
        q=q,
        mu=st.mu,
        tau=st.tau,
        tau_i=st.tau_i,
        delta=st.delta,
        points=st.points,
        joints=arm.joint_positions(theta),
        targets=controller.subsystems.targets,
        H=st.energy,
        K=st.kinetic,
        U=st.stops,
        E=st.error,
        Q=st.potential,
        dissipated=ys[:, -1],
        displacement=joint_displacement(theta, theta0),
        manipulability=manipulability(arm, theta),
        status=status,
        steps=steps,
    )


# ----------------------------------------------------------------------------------------------
# Configs


@dataclasses.dataclass(frozen=True)
class SubsystemConfig:
    """One subsystem, in the order of the scene's ``points``.

    Attributes:
        target: X_v^{i*} [m]: coordinates, ``hold`` (the point's initial position) or ``base``
            (the origin of the task coordinates).
        weight: Diagonal of W^i [N/m], one per task coordinate.
        damping: Diagonal of B^i [N m s/rad], one per joint.
    """

    target: Literal["hold", "base"] | tuple[float, ...]
    weight: tuple[float, ...]
    damping: tuple[float, ...]

    def check(self) -> None:
        """Positive weights, non-negative damping."""
        if not all(w > 0 for w in self.weight):
            raise ValueError(f"weight: every w_j must be > 0, got {list(self.weight)}")
        if not all(b >= 0 for b in self.damping):
            raise ValueError(f"damping: every B_jj must be >= 0, got {list(self.damping)}")


@dataclasses.dataclass(frozen=True)
class PotentialConfig:
    """The potential Q: ``name`` in :data:`vanet.potentials.POTENTIALS` and its ε."""

    name: str = "constant"
    epsilon: float = 1.0

    def check(self) -> None:
        """A registered name and ε > 0."""
        if self.name not in POTENTIALS:
            raise ValueError(
                f"name: unknown potential {self.name!r} (known: {', '.join(POTENTIALS)})"
            )
        if not self.epsilon > 0:
            raise ValueError(f"epsilon: must be > 0 (Q > 0), got {self.epsilon}")


@dataclasses.dataclass(frozen=True)
class MultiplierConfig:
    """μ = γ(q) (40)-(42): γ_max, q(0), α, and whether α is scaled by γ'(q) (Sec. IV-D.2)."""

    gamma_max: float = 50.0
    q0: float = 0.1
    alpha: float = 1e-7
    scaled: bool = True

    def check(self) -> None:
        """γ_max > 0 and α >= 0."""
        if not self.gamma_max > 0:
            raise ValueError(f"gamma_max: must be > 0, got {self.gamma_max}")
        if not self.alpha >= 0:
            raise ValueError(f"alpha: must be >= 0, got {self.alpha}")

    def build(self) -> Multiplier:
        """The :class:`Multiplier`."""
        return Multiplier(self.gamma_max, self.alpha, self.scaled)


@dataclasses.dataclass(frozen=True)
class StopsConfig:
    """Stops at the joint limits (:class:`vanet.dynamics.JointStops`): k [N m/rad], c [N m s/rad²]."""

    stiffness: float = 2.0e3
    damping: float = 200.0

    def check(self) -> None:
        """Stiffness > 0, damping >= 0."""
        if not self.stiffness > 0:
            raise ValueError(f"stiffness: must be > 0, got {self.stiffness}")
        if not self.damping >= 0:
            raise ValueError(f"damping: must be >= 0, got {self.damping}")


@dataclasses.dataclass(frozen=True)
class IntegratorConfig:
    """The integrator: ``name`` in :data:`vanet.dynamics.INTEGRATORS`, its (first) step and tolerances."""

    name: str = "dopri5"
    dt: float = 0.001
    rtol: float = 1e-6
    atol: float = 1e-8

    def check(self) -> None:
        """A registered name, dt > 0, positive tolerances."""
        if self.name not in INTEGRATORS:
            raise ValueError(
                f"name: unknown integrator {self.name!r} (known: {', '.join(INTEGRATORS)})"
            )
        if not self.dt > 0:
            raise ValueError(f"dt: must be > 0, got {self.dt}")
        if not (self.rtol > 0 and self.atol > 0):
            raise ValueError(f"rtol, atol: must be > 0, got {self.rtol}, {self.atol}")

    def build(self) -> Integrator:
        """The integrator."""
        cls = INTEGRATORS[self.name]
        if issubclass(cls, EmbeddedRK):
            return cls(self.dt, self.rtol, self.atol)
        return cls(self.dt)


@dataclasses.dataclass(frozen=True)
class ControlSettings:
    """The ``control:`` section.

    Attributes:
        subsystems: One per scene point, in the same order.
        potential: Q of (32)/(34).
        multiplier: μ = γ(q) (40)-(42).
        gravity: g [m/s²] along −y (vertical plane); 0 for the horizontal plane.
        stops: Mechanical stops at the joint limits; ``null`` lets the joints turn freely.
        kinematics: Where each subsystem gets X_v^i and J_v^i: ``exact`` (the analytic kinematics),
            ``exact-network`` (the exact kinematics as a network, J_v^i by autograd: the path a
            trained network takes) or the path of a training checkpoint (``runs/<name>/checkpoint.pt``)
            holding every point (its outputs, J_v^i = its input gradient by autograd).
        integrator: The ODE integrator.
        t_final: Final time [s].
        record_dt: Sampling interval of the outputs [s].
        rest_velocity: Stop when max |θ̇_j| [rad/s] ...
        rest_delta: ... and |δ| [N m] are below these.
    """

    subsystems: tuple[SubsystemConfig, ...] = ()
    potential: PotentialConfig = PotentialConfig()
    multiplier: MultiplierConfig = MultiplierConfig()
    gravity: float = 9.80665
    stops: StopsConfig | None = None  # the paper's plant has no stops; they are vanet's option
    kinematics: str = "exact"
    integrator: IntegratorConfig = IntegratorConfig()
    t_final: float = 30.0
    record_dt: float = 0.01
    rest_velocity: float = 1e-4
    rest_delta: float = 1e-4

    def check(self) -> None:
        """Positive times and tolerances, gravity >= 0."""
        for key in ("t_final", "record_dt", "rest_velocity", "rest_delta"):
            if not getattr(self, key) > 0:
                raise ValueError(f"{key}: must be > 0, got {getattr(self, key)}")
        if self.gravity < 0:
            raise ValueError(f"gravity: must be >= 0 (it acts along -y), got {self.gravity}")


@dataclasses.dataclass(frozen=True)
class ControlConfig(SceneConfig):
    """Top-level schema of ``vanet control`` (Sec. IV): the scene plus the ``control:`` section."""

    control: ControlSettings = ControlSettings()

    def check(self) -> None:
        """The scene, and subsystem sizes matching the points, the joints and the task space."""
        check_scene(self)
        if self.arm.backend != "analytic":
            raise ValueError("arm.backend: the dynamics need a planar (analytic) arm")
        subs = self.control.subsystems
        if len(subs) != len(self.points):
            raise ValueError(
                f"control.subsystems: {len(subs)} given for {len(self.points)} points (one each)"
            )
        m, l = self.arm.n_joints, 3 if self.arm.orientation else 2
        for i, s in enumerate(subs):
            key = f"control.subsystems[{i}]"
            if not isinstance(s.target, str) and len(s.target) != l:
                raise ValueError(f"{key}.target: expected {l} coordinates, got {len(s.target)}")
            if len(s.weight) != l:
                raise ValueError(f"{key}.weight: expected {l} values, got {len(s.weight)}")
            if len(s.damping) != m:
                raise ValueError(f"{key}.damping: expected {m} values, got {len(s.damping)}")


def subsystem_kinematics(
    source: str, arm: PlanarArm, points: Sequence[VirtualPoint]
) -> VirtualKinematics:
    """The subsystems' own virtual arms from ``source`` (see :class:`ControlSettings`)."""
    if source == "exact":
        return ExactKinematics(arm, points)
    if source == "exact-network":
        net: KinematicsNetwork = ExactNetwork(arm, points)
    else:
        from vanet.checkpoint import load_network  # deferred: loading pulls in training

        net = load_network(source, arm=arm)
        missing = [p.label(arm.n_joints) for p in points if p not in net.points]
        if missing:
            raise ConfigError(
                f"control.kinematics: {source} has no subsystem for {', '.join(missing)}"
            )
    return NetworkKinematics([net.select([net.points.index(p)]) for p in points])


def build_controller(cfg: ControlConfig) -> tuple[Controller, torch.Tensor]:
    """The controller of a config and its initial posture θ(0) (m,)."""
    arm = cfg.arm.build()
    points = cfg.virtual_points()
    theta0 = cfg.initial_posture()
    ctl = cfg.control
    start = arm.points(theta0[None], points)[0]  # (n, l)
    targets = []
    for i, s in enumerate(ctl.subsystems):
        if s.target == "hold":
            targets.append(start[i])
        elif s.target == "base":
            targets.append(torch.zeros_like(start[i]))
        else:
            targets.append(torch.tensor(s.target, dtype=torch.float64))
    n = len(points)
    subsystems = Subsystems(
        subsystem_kinematics(ctl.kinematics, arm, points),
        torch.stack(targets),
        torch.tensor([s.weight for s in ctl.subsystems], dtype=torch.float64),
        torch.tensor([s.damping for s in ctl.subsystems], dtype=torch.float64),
        torch.full((n,), 1.0 / n, dtype=torch.float64),
    )
    potential = POTENTIALS[ctl.potential.name](arm, theta0, ctl.potential.epsilon)
    stops = None
    if ctl.stops is not None:
        stops = JointStops(arm.limits(), ctl.stops.stiffness, ctl.stops.damping)
    dynamics = PlanarDynamics(arm, ctl.gravity, stops)
    return Controller(dynamics, subsystems, potential, ctl.multiplier.build()), theta0


def run_config(cfg: ControlConfig, progress: bool = False) -> ControlResult:
    """Build the controller of ``cfg`` and simulate it (:func:`simulate`)."""
    controller, theta0 = build_controller(cfg)
    ctl = cfg.control
    return simulate(
        controller,
        theta0,
        ctl.multiplier.q0,
        ctl.integrator.build(),
        ctl.t_final,
        record_dt=ctl.record_dt,
        rest_velocity=ctl.rest_velocity,
        rest_delta=ctl.rest_delta,
        progress=progress,
    )


__all__ = [
    "ControlConfig",
    "ControlResult",
    "ControlState",
    "Controller",
    "ExactKinematics",
    "Multiplier",
    "NetworkKinematics",
    "SubsystemOutput",
    "Subsystems",
    "build_controller",
    "run_config",
    "simulate",
]
