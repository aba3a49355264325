r"""Trajectory-generation mode (Sec. III-A.2, III-B, III-C.2): frozen networks driven to equilibrium.

Each subsystem k owns a frozen network X_v^k = f^k(θ) and a planner (X_v^{k*}, W^k). Its
contribution to the motion is its weighted squared error (7) and steepest-descent vector (12)

.. math::
    E^k = ½ (X_v^{k*} - X_v^k)^T W^k (X_v^{k*} - X_v^k), \qquad
    δ^k = -∂E^k/∂θ = J_v^{kT} W^k (X_v^{k*} - X_v^k),

with J_v^k back-propagated through the subsystem's network. The input units' state u moves by (4),
θ = ḡ(u) (8) with the output function (24), and the multipliers by (6):

.. math::
    du/ds = η A ḡ' p, \quad p = Δ^TΛ + [θ(0) - θ], \qquad
    dλ^i/ds = η |δ| |θ(0) - θ| / Σ_k E^k.

The gain factor is re-derived (``docs/generation.md``: the printed (5) and (11) disagree) so that V
(9) decreases at a known rate:

.. math::
    A = \frac{½ |Δ^TΛ|^2 + |δ| |θ(0) - θ|}{|ḡ' p|^2}, \qquad dV/ds = -\frac{η}{2} |Δ^TΛ|^2

(``gain: quadratic``, the square of the printed (5), for which A tends to a constant as λ → ∞ as
Sec. III-A states), or with ½|Δ^TΛ| in the numerator and dV/ds = -η/2 |Δ^TΛ| (``gain: linear``,
the rate (11) as printed).

All subsystems start from the same θ(0) and obey the same law with the exchanged sums, so their
copies θ^i are identical: one θ per batch element is kept. Every quantity the motion needs is a sum
over subsystems (Σ λ^k δ^k, Σ δ^k, Σ E^k, Σ λ^k E^k and, for the implicit integrator, the
Gauss-Newton matrix Σ λ^k J^kᵀ W^k J^k); :mod:`vanet.exchange` adds the holders' partial sums.
Fixed joints (26) have du_j/ds = 0, applied as ḡ'_j = 0 in (4) and (5).
"""

from __future__ import annotations

import dataclasses
import enum
from collections.abc import Sequence
from typing import Literal, NamedTuple

import torch

from vanet.errors import ArmError, ConfigError
from vanet.exchange import Exchange, InProcessExchange
from vanet.integrators import INTEGRATORS
from vanet.networks.base import KinematicsNetwork
from vanet.planning import Planner
from vanet.progress import bar as progress_bar

#: An equilibrium at which |ḡ'p| vanishes while the free part of p is at least this fraction of
#: |Δ^TΛ| + |θ(0) - θ| is held by the joint limits (ḡ' = 0 there), not by balanced forces.
BLOCKED = 1e-3

# ----------------------------------------------------------------------------------------------
# The output function of the input units (24), its slope and its inverse


def output(u: torch.Tensor, limits: torch.Tensor) -> torch.Tensor:
    """Eq. (24): θ_j = g_j(u_j) = r_j/2 sin u_j + r_j/2 + θ_j,min, so (25) holds for any u.

    Args:
        u: (B, m) input-unit states.
        limits: (m, 2) joint limits (θ_min, θ_max) [rad]; r_j = θ_j,max - θ_j,min.

    Returns:
        (B, m) joint angles θ [rad].
    """
    lo, hi = limits[:, 0], limits[:, 1]
    half = 0.5 * (hi - lo)
    return half * torch.sin(u) + half + lo


def output_inverse(theta: torch.Tensor, limits: torch.Tensor) -> torch.Tensor:
    """u(0) = ḡ^{-1}(θ(0)) = asin(2 (θ - θ_min)/r - 1) in [-π/2, π/2], (B, m)."""
    lo, hi = limits[:, 0], limits[:, 1]
    return torch.asin((2.0 * (theta - lo) / (hi - lo) - 1.0).clamp(-1.0, 1.0))


# ----------------------------------------------------------------------------------------------
# Options, statuses and the result


@dataclasses.dataclass(frozen=True)
class SolverConfig:
    """How the flow is integrated and when it stops.

    Attributes:
        eta: η > 0, the time constant of (4) and (6).
        lambda0: λ^i(0) > 0 (6): one value for every subsystem or one per subsystem.
        gain: ``quadratic`` (dV/ds = -η/2 |Δ^TΛ|², the default) or ``linear`` (dV/ds =
            -η/2 |Δ^TΛ|, the rate (11) as printed); see the module docstring.
        integrator: A name of :data:`vanet.integrators.INTEGRATORS`.
        atol: Absolute local-error tolerance of u [rad] (Λ is left to the V test).
        rtol: Relative local-error tolerance of u.
        tol: Converged when every required point (:attr:`Planner.required`; every point if none
            is required) is within ``tol`` [m] of its target in its weighted coordinates.
        stationary_tol: At rest with δ ≈ 0 when |δ| <= ``stationary_tol`` Σ_k E^k [1/rad]: no
            joint motion lowers E to first order (a least-squares point, A → 0).
        trap_gain: At rest with A → ∞ when the scale-free gain Â = A (r̄/2)² (|Δ^TΛ| + |θ(0) -
            θ|)² / (numerator of A) exceeds this (r̄ is the largest joint range): the flow cannot
            lower V any more (the paper's detection of a system trap through A).
        max_steps: Accepted steps per batch element before stopping with ``max_steps``.
        first_step: The first step moves the fastest input unit by this much [rad].
        min_step: A step η h below ``min_step`` (1 + η s) also means the flow is at rest.
    """

    eta: float = 1.0
    lambda0: float | tuple[float, ...] = 10.0
    gain: Literal["quadratic", "linear"] = "quadratic"
    integrator: str = "implicit-euler"
    atol: float = 1e-3
    rtol: float = 1e-3
    tol: float = 1e-4
    stationary_tol: float = 1e-6
    trap_gain: float = 1e12
    max_steps: int = 2000
    first_step: float = 0.05
    min_step: float = 1e-12

    def check(self) -> None:
        """Positive constants and a known integrator."""
        for name in ("eta", "atol", "rtol", "tol", "stationary_tol", "trap_gain", "first_step"):
            if not getattr(self, name) > 0:
                raise ValueError(f"{name}: must be > 0, got {getattr(self, name)}")
        lam = self.lambda0 if isinstance(self.lambda0, tuple) else (self.lambda0,)
        if not lam or any(not v > 0 for v in lam):
            raise ValueError(f"lambda0: every λ^i(0) must be > 0, got {self.lambda0!r}")
        if self.integrator not in INTEGRATORS:
            names = ", ".join(INTEGRATORS)
            raise ValueError(f"integrator: must be one of {names}, got {self.integrator!r}")
        if self.max_steps < 1:
            raise ValueError(f"max_steps: must be >= 1, got {self.max_steps}")
        if not 0 < self.min_step < 1:
            raise ValueError(f"min_step: must be in (0, 1), got {self.min_step}")


class Status(str, enum.Enum):
    """How a batch element's motion ended."""

    CONVERGED = "converged"
    STATIONARY = "stationary"
    LOCAL_MINIMUM = "local_minimum"
    MAX_STEPS = "max_steps"
    RUNNING = "running"

    def describe(self) -> str:
        """One line in words."""
        return _WORDS[self]


_WORDS = {
    Status.CONVERGED: "every required point reached its target",
    Status.STATIONARY: (
        "at rest short of the targets: the subsystems' pulls and the posture term balance "
        "(least-squares point of an over-constrained, singular or out-of-reach set)"
    ),
    Status.LOCAL_MINIMUM: "system trap (A → ∞): joint limits hold the arm short of the targets",
    Status.MAX_STEPS: "step limit reached before an equilibrium",
    Status.RUNNING: "running",
}
_CODES = tuple(Status)


@dataclasses.dataclass(frozen=True)
class Trajectory:
    """A generated motion of B batch elements, padded to the longest with each element's last row.

    Element b's own rows are ``[:, : steps[b] + 1]``. With T rows, n subsystems, m joints, l task
    coordinates:

    Attributes:
        s: (B, T) time variable s.
        theta: (B, T, m) joint angles [rad] (within the limits (25) by construction).
        points: (B, T, n, l) virtual end-points X_v^k [m].
        V: (B, T) Lyapunov function (9) with the plan of the step that starts at the row.
        E: (B, T, n) weighted squared errors E^k (7).
        lam: (B, T, n) multipliers λ^k.
        A: (B, T) gain factor A; inf where ḡ'p = 0.
        delta: (B, T) |δ|, the norm of the summed steepest-descent vector.
        targets: (B, T, n, l) desired points X_v^{k*} of the step that starts at the row [m].
        weights: (B, T, n, l) diagonals of W^k of that step.
        steps: (B,) accepted steps of each element.
        status: How each element ended.
    """

    s: torch.Tensor
    theta: torch.Tensor
    points: torch.Tensor
    V: torch.Tensor
    E: torch.Tensor
    lam: torch.Tensor
    A: torch.Tensor
    delta: torch.Tensor
    targets: torch.Tensor
    weights: torch.Tensor
    steps: torch.Tensor
    status: tuple[Status, ...]

    @property
    def error(self) -> torch.Tensor:
        """(B, n) final distance of each point from its target [m]."""
        return (self.targets[:, -1] - self.points[:, -1]).norm(dim=-1)

    def element(self, b: int) -> Trajectory:
        """Batch element ``b`` alone, with its own rows only (B = 1)."""
        t = int(self.steps[b]) + 1
        fields = {
            f.name: getattr(self, f.name)[b : b + 1, :t]
            for f in dataclasses.fields(self)
            if f.name not in ("steps", "status")
        }
        return Trajectory(**fields, steps=self.steps[b : b + 1], status=(self.status[b],))

    def arrays(self) -> dict[str, object]:
        """The arrays of ``trajectory.npz``: every tensor field, and ``status`` as strings."""
        out: dict[str, object] = {
            f.name: getattr(self, f.name) for f in dataclasses.fields(self) if f.name != "status"
        }
        out["lambda"] = out.pop("lam")
        out["status"] = [st.value for st in self.status]
        return out


# ----------------------------------------------------------------------------------------------
# Holders: one frozen network and the subsystems it serves


class Kinematics(NamedTuple):
    """A holder's network outputs at θ: points (B, n_h, l) [m] and Jacobians (B, n_h, l, m)."""

    points: torch.Tensor
    jacobian: torch.Tensor


class Contribution(NamedTuple):
    """A holder's share of the motion at θ for a plan.

    Attributes:
        sums: (B, 2m + 2 + m²) partial sums [Σ λ^k δ^k, Σ δ^k, Σ E^k, Σ λ^k E^k, Σ λ^k J^kᵀW^kJ^k].
        E: (B, n_h) weighted squared errors (7).
        error: (B, n_h) distance of each point from its target in its weighted coordinates [m].
    """

    sums: torch.Tensor
    E: torch.Tensor
    error: torch.Tensor


class SubsystemGroup:
    """Subsystems served by one frozen network: their points, errors and partial sums.

    Args:
        network: The network holding exactly these subsystems, ``(B, m) -> (B, n_h, l)``; it is
            frozen (``requires_grad=False``, eval mode): weights never change in this mode.
        planners: One planner per subsystem, in the network's output order.
    """

    def __init__(self, network: KinematicsNetwork, planners: Sequence[Planner]):
        if len(planners) != network.n_points:
            raise ConfigError(f"{network.n_points} subsystems but {len(planners)} planners")
        self.network = network.requires_grad_(False).eval()
        self.planners = tuple(planners)
        self._units: dict = {}

    @property
    def n(self) -> int:
        """Number of subsystems in the group."""
        return len(self.planners)

    @property
    def required(self) -> torch.Tensor:
        """(n_h,) which subsystems must reach their targets for convergence."""
        return torch.tensor([pl.required for pl in self.planners])

    def reset(self, points: torch.Tensor) -> None:
        """Start the planners at the initial points (B, n_h, l)."""
        for k, planner in enumerate(self.planners):
            planner.reset(points[:, k])

    def plan(self, points: torch.Tensor, s: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        """Each planner's target and weights from its own point: two (B, n_h, l) tensors."""
        plans = [pl.plan(points[:, k], s) for k, pl in enumerate(self.planners)]
        return torch.stack([p.target for p in plans], 1), torch.stack([p.weight for p in plans], 1)

    def kinematics(self, theta: torch.Tensor) -> Kinematics:
        """Points and Jacobians J_v^k = ∂X_v^k/∂θ by back-propagation through the network.

        One backward pass: the network is evaluated on n_h l copies of θ, copy c carrying the
        unit cotangent of output coordinate c, so the gradient of copy c is row c of J_v.
        """
        b, m = theta.shape
        k = self.n * self.network.task_dim
        copies = theta.detach().repeat(k, 1).requires_grad_(True)  # (k B, m)
        with torch.enable_grad():
            x = self.network(copies)  # (k B, n_h, l)
            key = (b, x.dtype, x.device)
            if key not in self._units:  # the unit cotangents, (k B, n_h, l)
                unit = torch.eye(k, dtype=x.dtype, device=x.device).reshape(k, 1, *x.shape[1:])
                self._units = {key: unit.expand(k, b, *x.shape[1:]).flatten(0, 1)}
            (grad,) = torch.autograd.grad(x, copies, self._units[key])
        jac = grad.reshape(k, b, m).transpose(0, 1).reshape(b, *x.shape[1:], m)
        return Kinematics(x[:b].detach(), jac)

    def contribution(
        self, kin: Kinematics, lam: torch.Tensor, targets: torch.Tensor, weights: torch.Tensor
    ) -> Contribution:
        """The group's errors (7), δ^k (12) and partial sums for multipliers ``lam`` (B, n_h)."""
        e = targets - kin.points  # (B, n_h, l)
        we = weights * e  # W^k e^k
        energy = 0.5 * (we * e).sum(-1)  # (B, n_h)
        lam_w = lam[..., None] * weights
        flat = kin.jacobian.flatten(1, 2)  # J_v^k stacked, (B, n_h l, m)
        # One product for Σ λ^k J^kᵀ W^k e^k, Σ J^kᵀ W^k e^k (the sums of δ^k (12)) and the
        # Gauss-Newton matrix Σ λ^k J^kᵀ W^k J^k: Jᵀ [λ W e | W e | λ W J], (B, m, 2 + m).
        right = torch.cat(
            (
                (lam_w * e).flatten(1)[..., None],
                we.flatten(1)[..., None],
                lam_w.flatten(1)[..., None] * flat,
            ),
            -1,
        )
        prod = flat.transpose(1, 2) @ right
        sums = torch.cat(
            (
                prod[..., 0],
                prod[..., 1],
                energy.sum(-1, keepdim=True),
                (lam * energy).sum(-1, keepdim=True),
                prod[..., 2:].flatten(1),
            ),
            -1,
        )
        error = torch.linalg.vector_norm(e * (weights > 0), dim=-1)
        return Contribution(sums, energy, error)


# ----------------------------------------------------------------------------------------------
# The generator


@dataclasses.dataclass
class _Flow:
    """The motion equations evaluated at one state for one plan."""

    kins: list[Kinematics]
    ydot: torch.Tensor  # (B, m + n) = (du/ds, dΛ/ds)
    stiff: torch.Tensor  # (B, m, m) Gauss-Newton ∂u̇/∂u
    grad: torch.Tensor  # (B, m) ∂V/∂u = -ḡ'p (∂V/∂λ^k = E^k, and every λ^k moves alike)
    V: torch.Tensor  # (B,)
    A: torch.Tensor  # (B,)
    at_rest: torch.Tensor  # (B,) bool: Â above trap_gain
    blocked: torch.Tensor  # (B,) bool: the free part of p is not small
    delta: torch.Tensor  # (B,) |δ|
    sum_e: torch.Tensor  # (B,)
    E: torch.Tensor  # (B, n)
    error: torch.Tensor  # (B, n)


class _Problem:
    """The flow with the step's plan fixed, as the integrators see it."""

    def __init__(self, gen: Generator, theta0, free, plans):
        self.gen, self.theta0, self.free, self.plans = gen, theta0, free, plans
        self.control = theta0.shape[-1]

    def evaluate(self, y: torch.Tensor) -> _Flow:
        kins = self.gen.kinematics(y[:, : self.control])
        return self.gen.flow(y, kins, self.theta0, self.free, self.plans)


class Generator:
    """The trajectory-generation mode of a set of subsystems.

    Args:
        groups: The holders (frozen networks with their subsystems' planners), in subsystem order.
        limits: (m, 2) joint limits [rad] of the output function (24).
        solver: Integration and stopping options.
        fixed: Joints whose input units are clamped (26): (m,) or (B, m) booleans, or None.
        exchange: How holders' partial sums are added (default: in-process).
        failures: (m,) or (B, m) time variable s at which each joint fails during the motion
            (inf: never); from then on (26) clamps it. Steps are shortened to end exactly there.
    """

    def __init__(
        self,
        groups: Sequence[SubsystemGroup],
        limits: torch.Tensor,
        solver: SolverConfig = SolverConfig(),
        fixed: torch.Tensor | None = None,
        exchange: Exchange | None = None,
        failures: torch.Tensor | None = None,
    ):
        try:
            solver.check()
        except ValueError as exc:
            raise ConfigError(f"solver.{exc}") from exc
        self.groups = tuple(groups)
        self.limits = limits
        self.solver = solver
        self.fixed = fixed
        self.failures = failures
        self.exchange = exchange or InProcessExchange()
        self.integrator = INTEGRATORS[solver.integrator](atol=solver.atol, rtol=solver.rtol)
        self._cache: dict = {}
        bounds = [0]
        for g in self.groups:
            bounds.append(bounds[-1] + g.n)
        #: The whole system's number of subsystems and the index of the first one held here.
        self.n, self.first = self.exchange.layout(bounds[-1])
        self._slices = [slice(a, b) for a, b in zip(bounds[:-1], bounds[1:])]

    @classmethod
    def from_network(
        cls,
        network: KinematicsNetwork,
        planners: Sequence[Planner],
        limits: torch.Tensor,
        solver: SolverConfig = SolverConfig(),
        fixed: torch.Tensor | None = None,
        split: bool = False,
    ) -> Generator:
        """One holder for all subsystems or, with ``split``, one per subsystem (``select``)."""
        if not split:
            groups = [SubsystemGroup(network, planners)]
        else:
            groups = [SubsystemGroup(network.select([k]), [pl]) for k, pl in enumerate(planners)]
        return cls(groups, limits, solver, fixed)

    # -- the motion equations ------------------------------------------------------------------

    def _bounds(self, like: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor]:
        """θ_min, r/2 (m,) and the largest r/2 of (24), in ``like``'s dtype and device (cached)."""
        key = (like.dtype, like.device)
        if key not in self._cache:
            limits = self.limits.to(like)
            half = 0.5 * (limits[:, 1] - limits[:, 0])
            self._cache[key] = (limits[:, 0], half, half.max())
        return self._cache[key]

    def kinematics(self, u: torch.Tensor) -> list[Kinematics]:
        """Every holder's points and Jacobians at θ = ḡ(u)."""
        lo, half, _ = self._bounds(u)
        theta = half * torch.sin(u) + half + lo  # (24)
        return [g.kinematics(theta) for g in self.groups]

    def flow(self, y, kins, theta0, free, plans) -> _Flow:
        """Eqs. (4)-(9) at state y = (u, Λ) for the holders' plans.

        Args:
            y: (B, m + n_local) input-unit states and the held subsystems' multipliers.
            kins: Each holder's :class:`Kinematics` at θ = ḡ(u).
            theta0: (B, m) θ(0).
            free: (B, m) 1 for the joints that move, 0 for the fixed ones (26).
            plans: Each holder's (targets, weights), (B, n_h, l) each.
        """
        opt = self.solver
        m = theta0.shape[-1]
        u, lam = y[:, :m], y[:, m:]
        lo, half, half_r = self._bounds(y)
        parts = [
            g.contribution(kin, lam[:, sl], *plan)
            for g, kin, sl, plan in zip(self.groups, kins, self._slices, plans)
        ]
        sums, energy, error = self.exchange.sum_and_gather(
            [c.sums for c in parts], [c.E for c in parts], [c.error for c in parts]
        )
        lam_delta, delta = sums[:, :m], sums[:, m : 2 * m]  # Δ^TΛ and δ, (B, m)
        sum_e, lam_e = sums[:, 2 * m], sums[:, 2 * m + 1]
        gauss_newton = sums[:, 2 * m + 2 :].reshape(-1, m, m)
        d = theta0 - (half * torch.sin(u) + half + lo)  # θ(0) - θ, (24)
        p = lam_delta + d
        slope = half * torch.cos(u)  # ḡ'
        scaled = slope * free  # ḡ' with the fixed joints' ḡ'_j = 0 (26)
        gp = scaled * p
        n_ld, n_delta, n_d = torch.linalg.vector_norm(torch.stack((lam_delta, delta, d)), dim=-1)
        num = (0.5 * n_ld**2 if opt.gain == "quadratic" else 0.5 * n_ld) + n_delta * n_d
        gp2 = (gp * gp).sum(-1)
        moving = gp2 > 0
        gain = torch.where(moving, num / torch.where(moving, gp2, 1.0), 0.0)  # A
        has_e = sum_e > 0
        dlam = torch.where(has_e, n_delta * n_d / torch.where(has_e, sum_e, 1.0), 0.0)
        # (4), and (6) with one rate for every λ^i.
        ydot = opt.eta * torch.cat((gain[:, None] * gp, dlam[:, None].expand_as(lam)), -1)
        eye = torch.eye(m, dtype=y.dtype, device=y.device)
        stiff = (-opt.eta * gain)[:, None, None] * (
            scaled[:, :, None] * (gauss_newton + eye) * scaled[:, None, :]
        )
        forces = n_ld + n_d
        inf = torch.full_like(num, torch.inf)
        return _Flow(
            kins=kins,
            ydot=ydot,
            stiff=stiff,
            grad=-slope * p,
            V=lam_e + 0.5 * (d * d).sum(-1),  # (9) with identical copies θ^k
            A=torch.where(moving, gain, torch.where(num > 0, inf, 0.0)),
            at_rest=(forces > 0) & (gp2 * opt.trap_gain <= (half_r * forces) ** 2),
            blocked=torch.linalg.vector_norm(free * p, dim=-1) > BLOCKED * forces,
            delta=n_delta,
            sum_e=sum_e,
            E=energy,
            error=error,
        )

    # -- the run -------------------------------------------------------------------------------

    def _start(self, theta0: torch.Tensor, lambda0) -> tuple[torch.Tensor, torch.Tensor]:
        """The state y(0) = (u(0), Λ(0)) (B, m + n_local) and the free-joint mask (B, m)."""
        b, m = theta0.shape
        limits = self.limits.to(theta0)
        fixed = torch.zeros(m, dtype=torch.bool) if self.fixed is None else self.fixed
        fixed = fixed.to(theta0.device).expand(b, m)
        lo, hi = limits[:, 0], limits[:, 1]
        outside = (theta0 < lo) | (theta0 > hi)
        at_limit = ((theta0 == lo) | (theta0 == hi)) & ~fixed
        for bad, why in ((outside, "outside"), (at_limit, "exactly at")):
            if bad.any():
                i, j = (int(v) for v in bad.nonzero()[0])
                hint = ": ḡ' = 0 there (24), the joint could never move" if why != "outside" else ""
                raise ArmError(
                    f"theta0[{i}][{j}] = {float(theta0[i, j]):g} rad is {why} joint {j + 1}'s "
                    f"limits [{float(lo[j]):g}, {float(hi[j]):g}]{hint}"
                )
        lam = torch.as_tensor(lambda0, dtype=theta0.dtype, device=theta0.device)
        if lam.ndim == 1 and lam.numel() not in (1, self.n):
            raise ArmError(f"lambda0: expected 1 or {self.n} values, got {lam.numel()}")
        lam = lam.expand(b, self.n) if lam.ndim < 2 else lam
        local = lam[:, self.first : self.first + self._slices[-1].stop]  # the held subsystems'
        y = torch.cat((output_inverse(theta0, limits), local), -1)
        return y, (~fixed).to(theta0.dtype)

    def run(self, theta0: torch.Tensor, lambda0=None, progress: bool = False) -> Trajectory:
        """Drive the networks' inputs from θ(0) to an equilibrium.

        Every batch element has its own step size and stops on its own; the elements still
        running are stepped together.

        Args:
            theta0: (B, m) or (m,) initial postures [rad], within the limits; a joint exactly at a
                limit has ḡ' = 0 and is refused unless fixed.
            lambda0: λ^i(0) of the whole system as a scalar, (n,) or (B, n) (default:
                ``solver.lambda0``); a holder of some subsystems keeps theirs.
            progress: Show a progress bar on stderr.

        Returns:
            The :class:`Trajectory`, with a :class:`Status` per batch element. An exception raised
            during the run (e.g. a lost rank) carries the trajectory so far as ``partial``
            (elements still running have the status ``running``).
        """
        opt = self.solver
        theta0 = theta0.reshape(-1, theta0.shape[-1])
        y, free = self._start(theta0, opt.lambda0 if lambda0 is None else lambda0)
        b, m = theta0.shape
        kins = self.kinematics(y[:, :m])
        for g, kin in zip(self.groups, kins):
            g.reset(kin.points)
        required = self.exchange.gather([g.required[None] for g in self.groups])[0]
        required = (required if required.any() else ~required).to(theta0.device)
        s = torch.zeros(b, dtype=theta0.dtype, device=theta0.device)
        fail = torch.full_like(theta0, torch.inf)
        if self.failures is not None:
            fail = fail.minimum(self.failures.to(theta0))
        h = torch.zeros_like(s)
        steps = torch.zeros(b, dtype=torch.long, device=theta0.device)
        running = _CODES.index(Status.RUNNING)
        status = torch.full_like(steps, running)
        fresh = torch.ones(b, dtype=torch.bool, device=theta0.device)
        records: list[tuple[torch.Tensor, dict[str, torch.Tensor]]] = []
        bar = progress_bar(desc="generation", enabled=progress)
        try:
            while True:
                idx = (status == running).nonzero()[:, 0]
                if idx.numel() == 0:
                    break
                every = idx.numel() == b

                def take(x, idx=idx, every=every):
                    return x if every else x[idx]

                def put(full, value, idx=idx, every=every):
                    return value if every else full.index_copy(0, idx, value)

                # Each holder's planners see their own points (the whole batch: they keep X(0)).
                plans = [tuple(map(take, g.plan(k.points, s))) for g, k in zip(self.groups, kins)]
                ya, th0, fr = take(y), take(theta0), take(free)
                pending = take(fail) > take(s)[:, None] * (1 + 1e-12)  # not failed yet
                fr = fr * pending
                kins_a = [Kinematics(take(k.points), take(k.jacobian)) for k in kins]
                fl = self.flow(ya, kins_a, th0, fr, plans)
                points, targets, weights, lam = self.exchange.gather_many(
                    [k.points for k in kins_a],
                    [t for t, _ in plans],
                    [w for _, w in plans],
                    [ya[:, m:]],
                )
                lo, half, _ = self._bounds(y)
                row = {
                    "s": take(s),
                    "theta": half * torch.sin(ya[:, :m]) + half + lo,
                    "points": points,
                    "V": fl.V,
                    "E": fl.E,
                    "lam": lam,
                    "A": fl.A,
                    "delta": fl.delta,
                    "targets": targets,
                    "weights": weights,
                }
                new_rows = take(fresh)
                if not bool(new_rows.all()):
                    row = {key: val[new_rows] for key, val in row.items()}
                records.append((idx[new_rows], row))
                done = self._verdict(fl, required, take(steps), take(h), take(s))
                status = put(status, torch.where(done >= 0, done, running))
                act = done < 0
                bar.update(1)
                bar.set_postfix(running=int(act.sum()))
                if not act.any():
                    continue
                ha = take(h)
                speed = fl.ydot[:, :m].abs().amax(-1)  # the first step moves u by first_step
                ha = torch.where(ha > 0, ha, opt.first_step / torch.where(speed > 0, speed, 1.0))
                until = torch.where(pending, take(fail) - take(s)[:, None], torch.inf)
                ha = ha.minimum(until.amin(-1))  # a step ends where a joint fails
                problem = _Problem(self, th0, fr, plans)
                prop = self.integrator.step(problem, ya, fl, torch.where(act, ha, 0.0))
                err = torch.nan_to_num(prop.error, nan=torch.inf)
                change = prop.y - ya  # every λ^k changes by the same amount (6)
                model = (fl.grad * change[:, :m]).sum(-1) + fl.sum_e * change[:, m]  # ~ΔV
                ok = act & (err <= 1.0) & torch.isfinite(prop.y).all(-1)
                ok = ok & torch.isfinite(prop.at.V)
                ok = ok & (prop.at.V <= fl.V + self.integrator.decrease * model)
                y = put(y, torch.where(ok[:, None], prop.y, ya))
                kins = [
                    Kinematics(*(put(full, part) for full, part in zip(k, _merge(ok, new, old))))
                    for k, new, old in zip(kins, prop.at.kins, kins_a)
                ]
                s = put(s, torch.where(ok, take(s) + ha, take(s)))
                steps = put(steps, take(steps) + ok.long())
                h = put(h, torch.where(act, self.integrator.resize(ha, err, ok), ha))
                fresh = put(torch.zeros_like(fresh), ok)
        except Exception as exc:
            if records:  # the motion up to the failure, e.g. for a lost rank's partial file
                exc.partial = _collect(records, status)  # type: ignore[attr-defined]
            raise
        finally:
            bar.close()
        return _collect(records, status)

    def _verdict(self, fl: _Flow, required, steps, h, s) -> torch.Tensor:
        """The status code each element would stop with now (-1: keep going)."""
        opt = self.solver
        conv = ((fl.error <= opt.tol) | ~required).all(-1)
        zero = fl.delta <= opt.stationary_tol * fl.sum_e  # δ ≈ 0: A → 0
        stuck = (h > 0) & (opt.eta * h < opt.min_step * (1 + opt.eta * s))
        rest = fl.at_rest | stuck  # A → ∞ (or the step collapses): V cannot decrease
        code = torch.full_like(steps, -1)
        for mask, st in (
            (steps >= opt.max_steps, Status.MAX_STEPS),
            (rest & fl.blocked, Status.LOCAL_MINIMUM),
            ((rest & ~fl.blocked) | zero, Status.STATIONARY),
            (conv, Status.CONVERGED),
        ):
            code = torch.where(mask, _CODES.index(st), code)
        return code


def _merge(ok: torch.Tensor, new: Kinematics, old: Kinematics) -> Kinematics:
    """Per element: the new kinematics where the step was accepted, else the old."""
    return Kinematics(
        torch.where(ok[:, None, None], new.points, old.points),
        torch.where(ok[:, None, None, None], new.jacobian, old.jacobian),
    )


def _collect(records: list[tuple[torch.Tensor, dict[str, torch.Tensor]]], status) -> Trajectory:
    """Each element's recorded rows in order, padded with its last row: (B, T, ...) fields.

    Element b's rows are its initial state and every accepted step's state, so it took
    (rows - 1) steps.
    """
    ids = torch.cat([i for i, _ in records])  # (R,) element of each recorded row
    order = torch.sort(ids, stable=True).indices  # grouped by element, in time order
    count = torch.bincount(ids, minlength=status.numel())
    start = torch.cumsum(count, 0) - count
    j = torch.arange(int(count.max()), device=ids.device)
    rows = order[start[:, None] + torch.minimum(j[None, :], count[:, None] - 1)]  # (B, T)
    fields = {key: torch.cat([r[key] for _, r in records])[rows] for key in records[0][1]}
    codes = tuple(_CODES[int(c)] for c in status)
    return Trajectory(**fields, steps=count - 1, status=codes)
