"""The dynamic control of Sec. IV on an arm in one call: :func:`control_arm`.

It assembles what a ``vanet control`` config describes — the plant (27), each subsystem's exact
virtual arm, the potential, the multiplier — and simulates the closed loop from rest at θ(0)::

    import vanet
    arm = vanet.PlanarArm([vanet.Link(0.8, 1.0, 0.4, 0.053333), ...])
    run = vanet.control_arm(
        arm, [vanet.VirtualPoint(3)], targets=[[0.0, 1.5]], theta0=[2.967, -2.792, -1.091],
        weights=[[300.0, 100.0]], damping=[[120.0, 160.0, 7.0]],
        options=vanet.ControlOptions(t_final=30.0),
    )
    run.status, run.theta[-1]

The defaults are the rules of the shipped configs: γ_max = 50, α = 1e-7 scaled by γ'(q) (Fig. 14's
printed law; the Fig. 12 configs set α₀ = 1, docs/control.md), q(0) = 0.1, ε = 1, gravity g₀
compensated, no joint stops, dopri5 at rtol 1e-6 from a 1 ms step.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import torch

from vanet.arms.planar import PlanarArm
from vanet.arms.virtual import VirtualPoint
from vanet.control.control_result import ControlResult
from vanet.control.law import Controller, Multiplier, Plant, Subsystems, VirtualKinematics
from vanet.control.options import ControlOptions
from vanet.control.potentials import POTENTIALS
from vanet.control.simulation import simulate
from vanet.dynamics.planar_dynamics import STANDARD_GRAVITY, JointStops, PlanarDynamics
from vanet.errors import ArgumentError
from vanet.integrators import Dopri5, ODEIntegrator
from vanet.networks.exact import ExactNetwork

F64 = torch.float64


def _kinematics(arm: Any, points: Sequence[VirtualPoint], plant: Any) -> VirtualKinematics:
    """Each subsystem's exact virtual arm: the closed form of a planar arm, or the plant's frames."""
    if isinstance(arm, PlanarArm) or getattr(arm, "planar", False):
        return ExactNetwork(arm, points).points_and_jacobian
    from vanet.dynamics.chain_points import ChainPoints  # deferred: the URDF model

    return ChainPoints(plant, points)


def control_arm(
    arm: Any,
    points: Sequence[VirtualPoint],
    targets: Any,
    theta0: Any,
    *,
    weights: Any,
    damping: Any,
    plant: Plant | None = None,
    gravity: float = STANDARD_GRAVITY,
    stops: JointStops | None = None,
    potential: str = "constant",
    epsilon: float = 1.0,
    multiplier: Multiplier | None = None,
    q0: float = 0.1,
    integrator: ODEIntegrator | None = None,
    options: ControlOptions | None = None,
) -> ControlResult:
    """Simulate the distributed PTP control (31)-(43) of ``arm`` from rest at ``theta0``.

    Args:
        arm: The arm: a :class:`~vanet.arms.planar.PlanarArm`, or a spatial
            :class:`~vanet.arms.chain.ChainArm` (positions) with its ``plant``.
        points: The n subsystems' virtual end-points, one subsystem each.
        targets: (n, l) their goals X_v^{i*} [m].
        theta0: (m,) the initial posture θ(0) [rad].
        weights: (n, l) the diagonals of W^i [N/m].
        damping: (n, m) the diagonals of B^i [N m s/rad].
        plant: The dynamics (27); default :class:`~vanet.dynamics.planar_dynamics.PlanarDynamics`
            of a planar arm with ``gravity`` and ``stops``. A URDF chain needs its
            :class:`~vanet.dynamics.chain_dynamics.ChainDynamics` here
            (``ChainDynamics.from_urdf(path, arm, gravity_vector)``).
        gravity: g [m/s²] along −y of a planar arm's default plant (compensated by the law).
        stops: The default plant's joint stops (None: the joints turn freely).
        potential: Q's name in :data:`vanet.control.potentials.POTENTIALS`.
        epsilon: Q's ε > 0.
        multiplier: μ = γ(q)'s law (default :class:`~vanet.control.law.Multiplier`'s).
        q0: q(0).
        integrator: The ODE integrator (default dopri5, dt 1 ms, rtol 1e-6, atol 1e-8).
        options: The simulation's options (default :class:`ControlOptions`'s).

    Returns:
        The sampled run (``status``: at the goal, at rest elsewhere or at the time cap).

    Raises:
        ArgumentError: No plant for a non-planar arm, or an unknown potential.
        VanetError: Shapes that do not fit the arm and points (the objects check their own).
    """
    if plant is None:
        if not isinstance(arm, PlanarArm):
            reason = "a URDF chain needs its ChainDynamics (ChainDynamics.from_urdf(...))"
            raise ArgumentError(f"control_arm: {reason}", "plant", reason)
        plant = PlanarDynamics(arm, gravity, stops)
    if potential not in POTENTIALS:
        reason = f"must be one of {', '.join(POTENTIALS)}, got {potential!r}"
        raise ArgumentError(f"control_arm: potential {reason}", "potential", reason)
    start = torch.as_tensor(theta0, dtype=F64)
    n = len(points)
    subsystems = Subsystems(
        _kinematics(arm, points, plant),
        torch.as_tensor(targets, dtype=F64),
        torch.as_tensor(weights, dtype=F64),
        torch.as_tensor(damping, dtype=F64),
        torch.full((n,), 1.0 / n, dtype=F64),
    )
    controller = Controller(
        plant,
        subsystems,
        POTENTIALS[potential](arm, start, epsilon),
        Multiplier() if multiplier is None else multiplier,
    )
    integrator = Dopri5(1e-3, 1e-6, 1e-8) if integrator is None else integrator
    return simulate(controller, start, q0, integrator, options)


__all__ = ["control_arm"]
