"""Which generators a compiled kernel covers; the structure and inputs of one that it does.

The structure is a :class:`~vanet.kernels.flow_spec.FlowSpec`.

Covered: one holder in this process (the in-process exchange) whose network has a closed form the
kernels implement -- the exact network of a planar arm or of a URDF chain (positions), the Fig. 5
networks (:class:`~vanet.networks.cumulative.SinusoidalNetwork`), the spatial network, or a
:class:`~vanet.generation.pose.PoseGroup` (pose coordinates) -- with goal, hold, base and pose
planners (constant or inverse-distance weights), every integrator and both modes, at most
:data:`MAX_JOINTS` joints. Not covered (the generator runs eager, and says why): obstacles (the
potential field's planners), joints that fail during the motion, the priority composition
(``solver.composition: priority``), the multilayer network, several holders or the distributed
exchange, and any planner, group or network of another class.
"""

from __future__ import annotations

from typing import Any

import torch

from vanet.arms import rotations
from vanet.arms.planar import PlanarArm
from vanet.generation.equilibrium import GROWTH, EquilibriumSteps
from vanet.generation.exchange import InProcessExchange
from vanet.generation.flow import BLOCKED
from vanet.generation.pose import PoseGroup
from vanet.generation.solver import CODES, SolverConfig, Status
from vanet.generation.subsystems import SubsystemGroup
from vanet.kernels.flow_spec import ChainGeometry, FlowSpec
from vanet.networks.cumulative import SinusoidalNetwork
from vanet.networks.exact import ExactNetwork
from vanet.networks.spatial import SpatialNetwork
from vanet.planning.planners import (
    POSE_DIM,
    BasePlanner,
    GoalPlanner,
    HoldPlanner,
    Planner,
    PosePlanner,
)

#: The largest arm a kernel is generated for: its m × m factorisation is unrolled (m³/6 terms).
MAX_JOINTS = 16
#: Constants of a chain's geometry below this are rounding of an exact zero (cos π/2 of a URDF's
#: rpy): they are dropped, so the kernel skips their products (a change below 1e-14 m).
NOISE = 1e-14
#: The solver options a kernel's arithmetic depends on (λ(0) is a state, ``record`` the host's).
SOLVER_FIELDS = (
    "eta", "gain", "tol", "stationary_tol", "trap_gain", "max_steps", "first_step", "min_step",
    "atol", "rtol", "stop",
)  # fmt: skip
_PLANNERS = (GoalPlanner, HoldPlanner, BasePlanner, PosePlanner)


def spec_of(generator: Any, chunk: int = 1) -> FlowSpec | str:
    """The kernel structure of ``generator``, or why no kernel covers it (one line).

    Args:
        generator: A :class:`~vanet.generation.Generator`.
        chunk: Iterations per kernel call.
    """
    if not isinstance(generator.exchange, InProcessExchange):
        return "the subsystems are exchanged between processes"
    if generator.solver.composition != "sum":
        return f"solver.composition: {generator.solver.composition} (the kernels compose by (4))"
    if generator.failures is not None and bool(torch.isfinite(generator.failures).any()):
        return "joints fail during the motion"
    if len(generator.groups) != 1:
        return "the subsystems are split over several holders"
    group = generator.groups[0]
    for k, pl in enumerate(group.planners):
        if type(pl) not in _PLANNERS:
            return f"subsystem {k + 1}'s planner is {type(pl).__name__}"
        if pl.schedule not in ("constant", "inverse-distance"):
            return f"subsystem {k + 1}'s weight schedule is {pl.schedule!r}"
    kin = _kinematics(group)
    if isinstance(kin, str):
        return kin
    kind, fields = kin
    pose = kind == "pose"
    if any(pl.pose != pose for pl in group.planners):
        return "a planner's coordinates are not the points'"
    m, l = group.network.n_joints, group.network.task_dim
    if m > MAX_JOINTS:
        return f"{m} joints (kernels are generated for at most {MAX_JOINTS})"
    lim = generator.limits.to(torch.float64)
    half = 0.5 * (lim[:, 1] - lim[:, 0])
    opt: SolverConfig = generator.solver
    required = [pl.required for pl in group.planners]
    optional = tuple(not r for r in required) if any(required) else (False,) * len(required)
    step = "equilibrium" if opt.mode == "equilibrium" else opt.integrator
    decrease = EquilibriumSteps.decrease if step == "equilibrium" else generator.integrator.decrease
    points = group.network.points
    return FlowSpec(
        m=m,
        n=len(points),
        l=l,
        kinematics=kind,
        links=tuple(p.link - 1 for p in points),
        at=tuple(float(p.at) for p in points),
        ends=tuple(p.link == m and p.at == 1.0 for p in points),
        lo=tuple(lim[:, 0].tolist()),
        half=tuple(half.tolist()),
        anchored=tuple(_anchored(pl, l) for pl in group.planners),
        inverse=tuple(pl.schedule == "inverse-distance" for pl in group.planners),
        optional=optional,
        solver=tuple((name, getattr(opt, name)) for name in SOLVER_FIELDS),
        integrator=step,
        decrease=float(decrease),
        growth=GROWTH,
        codes=tuple(
            CODES.index(st)
            for st in (
                Status.CONVERGED,
                Status.STATIONARY,
                Status.LOCAL_MINIMUM,
                Status.MAX_STEPS,
                Status.RUNNING,
            )
        ),  # type: ignore[arg-type]  # fmt: skip
        blocked=BLOCKED,
        chunk=chunk,
        **fields,
    )


def _kinematics(group: SubsystemGroup) -> tuple[str, dict] | str:
    """The kernel's kinematics of ``group`` and its fields of :class:`FlowSpec`, or why none."""
    none: dict[str, Any] = {"coefficients": None, "angle_links": None, "chain": None}
    net = group.network
    if type(group) is PoseGroup:
        return "pose", {**none, "chain": _geometry(group.arm.structure())}
    if type(group) is not SubsystemGroup:
        return f"the holder is a {type(group).__name__}"
    if isinstance(net, SinusoidalNetwork):
        coef = net.coefficients().to(torch.float64)
        return "planar", {**none, "coefficients": _rows(coef)}
    if type(net) is SpatialNetwork:
        geo = _geometry_of(net.axes, net.rotations, net.base, net.offsets.detach(), None)
        return "chain", {**none, "chain": geo}
    if type(net) is not ExactNetwork:
        return f"the network is {type(net).__name__} (no closed form in the kernels)"
    arm = net.arm
    if isinstance(arm, PlanarArm):
        lengths = arm.lengths().to(torch.float64)
        coef = torch.zeros(len(net.points), net.n_joints, dtype=torch.float64)
        for i, p in enumerate(net.points):
            coef[i, : p.link - 1] = lengths[: p.link - 1]
            coef[i, p.link - 1] = p.at * lengths[p.link - 1]
        links = tuple(p.link - 1 for p in net.points) if arm.orientation else None
        return "planar", {**none, "coefficients": _rows(coef), "angle_links": links}
    if hasattr(arm, "structure") and not getattr(arm, "orientation", True):
        return "chain", {**none, "chain": _geometry(arm.structure())}
    return f"the exact network of {type(arm).__name__} with these coordinates"


def _geometry(structure) -> ChainGeometry:
    s = structure
    return _geometry_of(s.axes, s.rotations[:-1], s.offsets[0], s.offsets[1:], s.rotations[-1])


def _geometry_of(axes, rotations, base, offsets, end) -> ChainGeometry:
    """The chain's constants, rounding noise dropped (:data:`NOISE`)."""
    axes, rotations = axes.to(torch.float64), rotations.to(torch.float64)
    x, y, z = axes.unbind(-1)
    zero = torch.zeros_like(x)
    k = torch.stack((zero, -z, y, z, zero, -x, -y, x, zero), -1).reshape(-1, 3, 3)
    rk = rotations @ k
    basis = tuple(
        tuple(_rows(mat) for mat in triple)
        for triple in zip(rotations, rk, rk @ k)  # R̄, R̄K, R̄K²
    )
    eye = torch.eye(3, dtype=torch.float64)
    return ChainGeometry(
        axes=_rows(axes),
        basis=basis,  # type: ignore[arg-type]
        base=tuple(_clean(base).tolist()),
        offsets=_rows(offsets),
        end=_rows(eye if end is None else end),  # type: ignore[arg-type]
    )


def _clean(t: torch.Tensor) -> torch.Tensor:
    t = t.to(torch.float64)
    return torch.where(t.abs() < NOISE, 0.0, t)


def _rows(t: torch.Tensor) -> tuple:
    return tuple(tuple(row) for row in _clean(t).tolist())


def _anchored(pl: Planner, l: int) -> tuple[bool, ...]:
    """Which target coordinates are the planner's own (else the point's current ones)."""
    if isinstance(pl, PosePlanner):
        return tuple(c for c in pl.controls for _ in range(3))
    return (True,) * l


def inputs(group: SubsystemGroup, b: int, like: torch.Tensor) -> tuple[torch.Tensor, ...]:
    """The planners' anchors (B, n, w) and weights (B, n, l) and floors (B, n), after their reset.

    The anchor is the fixed target: a goal (one or one per element), the initial point (hold),
    the origin (base); on pose coordinates followed by R* = exp φ* row by row (w = l + 9).
    """
    l = group.network.task_dim
    anchors, weights, floors = [], [], []
    for pl in group.planners:
        if isinstance(pl, HoldPlanner):
            assert pl.x0 is not None
            anchor = pl.x0.to(like)
        elif isinstance(pl, BasePlanner):
            anchor = like.new_zeros(l)
        else:
            anchor = torch.as_tensor(pl.goal, dtype=like.dtype, device=like.device)  # type: ignore[attr-defined]
        anchors.append(anchor.expand(b, l))
        w = torch.as_tensor(pl.weight, dtype=like.dtype, device=like.device)
        weights.append(w.expand(b, l))
        floors.append(like.new_full((b,), float(pl.min_distance)))
    anchor = _stack(anchors)
    if l == POSE_DIM:
        anchor = torch.cat((anchor, rotations.exp(anchor[..., 3:]).flatten(-2)), -1)
    return anchor.contiguous(), _stack(weights), _stack(floors)


def _stack(parts: list[torch.Tensor]) -> torch.Tensor:
    """``torch.stack(parts, 1)``, contiguous; one part's a view where it can be (one operation)."""
    if len(parts) == 1:
        return parts[0].unsqueeze(1).contiguous()
    return torch.stack(parts, 1)
