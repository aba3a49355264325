"""The motion equations (4)-(9) of a set of holders: what the integrators step.

Every quantity the motion needs is a sum over subsystems (Σ λ^k δ^k, Σ δ^k, Σ E^k, Σ λ^k E^k and,
for the linearly implicit integrators, the Gauss-Newton matrix Σ λ^k J^kᵀ W^k J^k);
:mod:`vanet.generation.exchange` adds the holders' partial sums. Fixed joints (26) have du_j/ds = 0, applied as
ḡ'_j = 0 in (4) and (5).
"""

from __future__ import annotations

import dataclasses
from collections.abc import Sequence
from typing import cast

import torch

from vanet.generation.exchange import Exchange
from vanet.generation.output_function import OutputFunction
from vanet.generation.priority import compose
from vanet.generation.solver import SolverConfig
from vanet.generation.subsystems import Kinematics, SubsystemGroup

#: An equilibrium at which |ḡ'p| vanishes while the free part of p is at least this fraction of
#: |Δ^TΛ| + |θ(0) - θ| is held by the joint limits (ḡ' = 0 there), not by balanced forces.
BLOCKED = 1e-3


@dataclasses.dataclass
class Slope:
    """What a step's proposal needs of the motion equations at one state (B elements)."""

    kins: list[Kinematics]
    theta: torch.Tensor  # (B, m) θ = ḡ(u) (24)
    ydot: torch.Tensor  # (B, m + n) = (du/ds, dΛ/ds)
    V: torch.Tensor  # (B,)
    sum_e: torch.Tensor  # (B,)


@dataclasses.dataclass
class Flow(Slope):
    """The motion equations at one state for one plan.

    What a step from the state, its verdict and its record need.
    """

    stiff: torch.Tensor  # (B, m, m) Gauss-Newton ∂u̇/∂u
    grad: torch.Tensor  # (B, m) ∂V/∂u = -ḡ'p (∂V/∂λ^k = E^k, and every λ^k moves alike)
    A: torch.Tensor  # (B,)
    at_rest: torch.Tensor  # (B,) bool: Â above trap_gain
    blocked: torch.Tensor  # (B,) bool: the free part of p is not small
    delta: torch.Tensor  # (B,) |δ|
    E: torch.Tensor  # (B, n)
    error: torch.Tensor  # (B, n)


class Motion:
    """Eqs. (4)-(9) for holders whose partial sums an exchange adds.

    Args:
        groups: The holders, in subsystem order.
        limits: (m, 2) joint limits [rad] of the output function (24).
        solver: η, the gain and the trap threshold.
        exchange: How the holders' partial sums are added.
    """

    def __init__(
        self,
        groups: Sequence[SubsystemGroup],
        limits: torch.Tensor,
        solver: SolverConfig,
        exchange: Exchange,
    ):
        self.groups = tuple(groups)
        self.output = OutputFunction(limits)
        self.solver = solver
        self.exchange = exchange
        bounds = [0]
        for g in self.groups:
            bounds.append(bounds[-1] + g.n)
        self.slices = [slice(a, b) for a, b in zip(bounds[:-1], bounds[1:])]
        self._eye: dict = {}

    def kinematics(self, u: torch.Tensor) -> list[Kinematics]:
        """Every holder's points and Jacobians at θ = ḡ(u)."""
        theta = self.output(u)
        return [g.kinematics(theta) for g in self.groups]

    def flow(self, y, kins, theta0, free, plans) -> Flow:
        """Eqs. (4)-(9) at state y = (u, Λ) for the holders' plans.

        Args:
            y: (B, m + n_local) input-unit states and the held subsystems' multipliers.
            kins: Each holder's :class:`Kinematics` at θ = ḡ(u).
            theta0: (B, m) θ(0).
            free: (B, m) 1 for the joints that move, 0 for the fixed ones (26).
            plans: Each holder's (targets, weights), (B, n_h, l) each.
        """
        return cast(Flow, self._equations(y, kins, theta0, free, plans, True))

    def slope(self, y, kins, theta0, free, plans) -> Slope:
        """The part of :meth:`flow` that a step's proposal needs: the slope and V."""
        return self._equations(y, kins, theta0, free, plans, False)

    def _equations(self, y, kins, theta0, free, plans, full: bool) -> Slope:
        """:meth:`flow` (``full``: a :class:`Flow`) or :meth:`slope`."""
        opt = self.solver
        if opt.composition == "priority":
            return self._priority(y, kins, theta0, free, plans, full)
        m = theta0.shape[-1]
        u, lam = y[:, :m], y[:, m:]
        parts = [
            g.contribution(kin, lam[:, sl], targets, weights, full=full)
            for g, kin, sl, (targets, weights) in zip(self.groups, kins, self.slices, plans)
        ]
        gathered = ([c.E for c in parts], [c.error for c in parts]) if full else ()
        sums, *per_point = self.exchange.sum_and_gather([c.sums for c in parts], *gathered)
        lam_delta, delta = sums[:, :m], sums[:, m : 2 * m]  # Δ^TΛ and δ, (B, m)
        sum_e, lam_e = sums[:, 2 * m], sums[:, 2 * m + 1]
        theta = self.output(u)
        d = theta0 - theta  # θ(0) - θ
        p = lam_delta + d
        slope = self.output.slope(u)  # ḡ'
        scaled = slope * free  # ḡ' with the fixed joints' ḡ'_j = 0 (26)
        gp = scaled * p
        n_ld, n_delta, n_d = torch.linalg.vector_norm(torch.stack((lam_delta, delta, d)), dim=-1)
        num = (0.5 * n_ld**2 if opt.gain == "quadratic" else 0.5 * n_ld) + n_delta * n_d
        gp2 = (gp * gp).sum(-1)
        ratio = num / gp2  # A where ḡ'p != 0; inf (num > 0) or nan (num = 0) where it is 0
        gain = torch.where(gp2 > 0, ratio, 0.0)
        dlam = torch.where(sum_e > 0, n_delta * n_d / sum_e, 0.0)
        # (4), and (6) with one rate for every λ^i.
        ydot = torch.cat((gain[:, None] * gp, dlam[:, None].expand(-1, lam.shape[1])), -1)
        if opt.eta != 1.0:
            ydot = opt.eta * ydot
        V = lam_e + 0.5 * (d * d).sum(-1)  # (9) with identical copies θ^k
        if not full:
            return Slope(kins, theta, ydot, V, sum_e)
        energy, error = per_point
        gauss_newton = sums[:, 2 * m + 2 :].reshape(-1, m, m)
        stiff = (-gain if opt.eta == 1.0 else -opt.eta * gain)[:, None, None] * (
            scaled[:, :, None] * (gauss_newton + self.eye(m, y)) * scaled[:, None, :]
        )
        forces = n_ld + n_d
        half_r = self.output.constants(y)[2]
        return Flow(
            kins,
            theta,
            ydot,
            V,
            sum_e,
            stiff=stiff,
            grad=-slope * p,
            A=torch.nan_to_num(ratio, nan=0.0, posinf=torch.inf),
            at_rest=(forces > 0) & (gp2 * opt.trap_gain <= (half_r * forces) ** 2),
            blocked=torch.linalg.vector_norm(free * p, dim=-1) > BLOCKED * forces,
            delta=n_delta,
            E=energy,
            error=error,
        )

    def _priority(self, y, kins, theta0, free, plans, full: bool) -> Slope:
        """:meth:`_equations` with ``solver.composition: priority`` (:mod:`~vanet.generation.priority`)."""
        c = compose(self, y, kins, theta0, free, plans, full)
        theta = self.output(y[:, : theta0.shape[-1]])
        if c.verdicts is None:
            return Slope(kins, theta, c.ydot, c.merit, c.sum_e)
        v = c.verdicts
        return Flow(
            kins, theta, c.ydot, c.merit, c.sum_e, stiff=v.stiff, grad=torch.zeros_like(theta),
            A=torch.ones_like(c.sum_e), at_rest=v.at_rest, blocked=v.blocked, delta=v.size,
            E=v.E, error=v.error,
        )  # fmt: skip

    def eye(self, m: int, like: torch.Tensor) -> torch.Tensor:
        """The (m, m) identity in ``like``'s dtype and device (kept)."""
        key = (m, like.dtype, like.device)
        if key not in self._eye:  # an ordinary tensor, also when first asked in inference mode
            with torch.inference_mode(False):
                self._eye[key] = torch.eye(m, dtype=like.dtype, device=like.device)
        return self._eye[key]


class Problem:
    """The flow with the step's plan fixed, as the integrators see it (``control`` = m: u)."""

    def __init__(self, motion: Motion, theta0, free, plans):
        self.motion, self.theta0, self.free, self.plans = motion, theta0, free, plans
        self.control = theta0.shape[-1]

    def evaluate(self, y: torch.Tensor) -> Slope:
        """The :class:`Slope` at state ``y`` (B, m + n_local)."""
        kins = self.motion.kinematics(y[:, : self.control])
        return self.motion.slope(y, kins, self.theta0, self.free, self.plans)
