"""What a control kernel is generated for: the structure of a closed loop, read off a Controller.

A kernel of the closed loop (:mod:`vanet.kernels.control_step`) is generated per
:class:`ControlStructure`: the plant's constants (a planar arm's links, or a URDF chain's joint
frames and inertials), the subsystems' points, l, the potential, the multiplier's law, the joint
stops and the integrator. Everything that varies between runs of one structure (goals, weights,
damping, γ_max, α, θ(0), the rest tests, t_final) is an input of the kernel, not a constant, so
one compiled kernel serves every such run. The structure is JSON-able: it is the kernel's key in
the cache (:class:`vanet.kernels.cache.KernelKey`).

:func:`structure_of` says which controllers a kernel covers and, for the others, why not (they
run eagerly): the plant :class:`~vanet.dynamics.planar_dynamics.PlanarDynamics` with the exact
kinematics of its planar arm, or :class:`~vanet.dynamics.chain_dynamics.ChainDynamics` of revolute
joints with :class:`~vanet.dynamics.chain_points.ChainPoints`; the three potentials of
:data:`vanet.control.potentials.POTENTIALS` (the manipulability's closed-form gradient on a planar
arm's position task only); the multiplier law (40)-(42) of :class:`~vanet.control.law.Multiplier`;
the ODE integrators of :data:`vanet.integrators.ODE_INTEGRATORS`.
"""

from __future__ import annotations

import dataclasses
from typing import Any

from vanet.arms.planar import PlanarArm
from vanet.control.law import Controller, Multiplier
from vanet.control.potentials import Constant, JointDisplacement, Manipulability
from vanet.dynamics.chain_dynamics import ChainDynamics
from vanet.dynamics.chain_points import ChainPoints
from vanet.dynamics.planar_dynamics import PlanarDynamics
from vanet.integrators import ODE_INTEGRATORS, ODEIntegrator, Rosenbrock
from vanet.networks.exact import ExactNetwork

Floats = tuple[float, ...]


@dataclasses.dataclass(frozen=True)
class ControlStructure:
    """The fixed part of a closed loop that a kernel is generated for (all Python numbers).

    Attributes:
        plant: ``planar`` (closed-form M, h of a planar arm) or ``chain`` (CRBA/RNEA of a URDF
            chain of revolute joints).
        links: planar: (length, mass, centre of mass, inertia) per link [m, kg, m, kg m²];
            chain: per joint the 16 entries of X_k (row-major), the axis a_k (3), the body's mass,
            centre of mass (3) and inertia about it (9, row-major), 32 numbers.
        points: The subsystems' points: planar (link, at); chain (link, and a o_k, the point's
            offset in its body's frame, 3) [m].
        lengths: The planar kinematics' link lengths [m] (empty for a chain).
        orientation: A planar task with the link angle (l = 3).
        potential: ``constant``, ``joint-displacement`` or ``manipulability``.
        epsilon: The potential's ε.
        bound: The manipulability's w̄ (0 for the others).
        scaled: The multiplier's α scaled by γ'(q) (Sec. IV-D.2).
        stops: (stiffness, damping) of the joint stops, or None.
        limits: (lower, upper) per joint [rad], the stops' limits (empty without stops).
        integrator: The integrator's name in :data:`vanet.integrators.ODE_INTEGRATORS`.
        tolerances: The integrator's (dt, rtol, atol, dt_min).
    """

    plant: str
    links: tuple[Floats, ...]
    points: tuple[Floats, ...]
    lengths: Floats
    orientation: bool
    potential: str
    epsilon: float
    bound: float
    scaled: bool
    stops: Floats | None
    limits: tuple[Floats, ...]
    integrator: str
    tolerances: Floats

    @property
    def m(self) -> int:
        """m, the number of joints."""
        return len(self.links)

    @property
    def n(self) -> int:
        """n, the number of subsystems."""
        return len(self.points)

    @property
    def l(self) -> int:  # noqa: E743 - the paper's l
        """l, the task coordinates of a point."""
        return 3 if self.plant == "chain" or self.orientation else 2

    @property
    def d(self) -> int:
        """The state's size, 2 m + 2: y = (θ, θ̇, q, D)."""
        return 2 * self.m + 2

    def description(self) -> dict[str, Any]:
        """The JSON-able description (the kernel's key)."""
        return dataclasses.asdict(self)


def _floats(values) -> Floats:
    return tuple(float(v) for v in values)


def _kinematics(controller: Controller) -> tuple[str, Any, Any] | str:
    """The subsystems' exact kinematics: (``planar`` or ``chain``, the arm, the points), or why not."""
    kin: Any = controller.subsystems.kinematics
    if isinstance(kin, ChainPoints):
        if not controller.shares_frames:
            return "the points are of another plant than the controller's"
        return "chain", kin.plant.arm, kin
    owner = getattr(kin, "__self__", None)
    if (
        isinstance(owner, ExactNetwork)
        and getattr(kin, "__func__", None) is ExactNetwork.points_and_jacobian
        and isinstance(owner.arm, PlanarArm)
    ):
        return "planar", owner.arm, owner.points
    return "the subsystems' kinematics are not the exact kinematics of a planar arm or a chain"


def _plant(controller: Controller, kind: str, kin: Any) -> tuple[Floats, ...] | str:
    """The plant's constants (:attr:`ControlStructure.links`), or why not."""
    dyn: Any = controller.dynamics
    if kind == "planar":
        if type(dyn) is not PlanarDynamics:
            return "a planar arm's kinematics on a plant other than PlanarDynamics"
        return tuple(_floats((lk.length, lk.mass, lk.com, lk.inertia)) for lk in dyn.arm.links)
    if type(dyn) is not ChainDynamics or set(dyn.model.kinds) != {"revolute"}:
        return "a chain plant other than ChainDynamics of revolute joints"
    model = dyn.model
    return tuple(
        _floats(
            (
                *model.tree[k].flatten().tolist(),
                *model.axes[k].tolist(),
                float(model.mass[k]),
                *model.com[k].tolist(),
                *model.inertia[k].flatten().tolist(),
            )
        )
        for k in range(model.n_joints)
    )


def _points(kind: str, arm: Any, points: Any) -> tuple[Floats, ...]:
    if kind == "planar":
        return tuple((float(p.link), float(p.at)) for p in points)
    offsets = arm.structure().offsets[1:]
    return tuple((float(p.link), *(p.at * offsets[p.link - 1]).tolist()) for p in points.points)


def _potential(controller: Controller, arm: Any) -> tuple[str, float] | str:
    """The potential's name and w̄, or why not (``arm``: the subsystems' kinematics)."""
    pot = controller.potential
    kind = type(pot)
    if kind is Constant:
        return "constant", 0.0
    if kind is JointDisplacement:
        return "joint-displacement", 0.0
    if isinstance(pot, Manipulability) and kind is Manipulability:
        if not isinstance(pot.arm, PlanarArm) or pot.arm.task_dim != 2:
            return "the manipulability's gradient in closed form needs a planar arm's position task"
        if pot.arm.lengths().tolist() != arm.lengths().tolist():
            return "the manipulability of another arm than the subsystems'"
        return "manipulability", float(pot.bound)
    return f"the potential {kind.__name__} has no kernel"


def _integrator(integrator: ODEIntegrator) -> str | None:
    for name, cls in ODE_INTEGRATORS.items():
        if type(integrator) is cls:
            return name
    return None


def structure_of(controller: Controller, integrator: ODEIntegrator) -> ControlStructure | str:
    """The structure a kernel of ``controller`` and ``integrator`` is generated for, or why none is.

    Returns:
        The structure, or a one-line reason the loop has no kernel (it runs eagerly then).
    """
    found = _kinematics(controller)
    if isinstance(found, str):
        return found
    kind, arm, points = found
    links = _plant(controller, kind, points)
    if isinstance(links, str):
        return links
    potential = _potential(controller, arm)
    if isinstance(potential, str):
        return potential
    mult = controller.multiplier
    fields = {f.name for f in dataclasses.fields(mult)} if dataclasses.is_dataclass(mult) else ()
    if type(mult) is not Multiplier or fields != {"gamma_max", "alpha", "scaled"}:
        return f"the multiplier {type(mult).__name__} has no kernel"
    name = _integrator(integrator)
    if name is None:
        return f"the integrator {type(integrator).__name__} has no kernel"
    stops = controller.dynamics.stops
    return ControlStructure(
        plant=kind,
        links=links,
        points=_points(kind, arm, points),
        lengths=_floats(arm.lengths()) if kind == "planar" else (),
        orientation=bool(kind == "planar" and arm.orientation),
        potential=potential[0],
        epsilon=float(controller.potential.epsilon),
        bound=potential[1],
        scaled=bool(mult.scaled),
        stops=None if stops is None else (stops.stiffness, stops.damping),
        limits=()
        if stops is None
        else tuple(zip(_floats(stops.lower.tolist()), _floats(stops.upper.tolist()))),
        integrator=name,
        tolerances=(integrator.dt, integrator.rtol, integrator.atol, integrator.dt_min),
    )


def is_rosenbrock(structure: ControlStructure) -> bool:
    """Whether the structure's integrator is a Rosenbrock method (it needs ∂f/∂y)."""
    return issubclass(ODE_INTEGRATORS[structure.integrator], Rosenbrock)


__all__ = ["ControlStructure", "is_rosenbrock", "structure_of"]
