"""The structure a generation kernel is generated for: :class:`FlowSpec` (pure data, JSON-able).

Everything in a spec is a Python number, string or tuple of them: the arm's geometry (the
coefficients of a planar arm's sinusoidal form, a chain's axes, fixed rotations and offsets), which
points are subsystems, their task coordinates, each planner's kind, the output function's limits
and the solver's constants. Two runs with equal specs share one compiled kernel; anything that
differs per run or per batch element (θ(0), goals, planner weights, λ(0)) is a kernel input.
"""

from __future__ import annotations

import dataclasses
from typing import Any

Vec = tuple[float, ...]
Mat3 = tuple[Vec, Vec, Vec]


@dataclasses.dataclass(frozen=True)
class ChainGeometry:
    """A revolute chain T_j = T_{j-1} Trans(o_{j-1}) R̄_{j-1} Rot(a_j, θ_j) as constants.

    Attributes:
        axes: (m, 3) unit joint axes a_j, each in its own frame.
        basis: Per joint (R̄, R̄K, R̄K²), three 3 x 3 matrices (K the axis' cross-product matrix),
            so that R̄ Rot(a, θ) = R̄ + sin θ R̄K + (1 − cos θ) R̄K².
        base: (3,) joint 1's origin o_0 [m].
        offsets: (m, 3) link offsets o_1 .. o_m [m].
        end: The end frame's fixed rotation R̄_m (the end-effector's frame, pose coordinates).
    """

    axes: tuple[Vec, ...]
    basis: tuple[tuple[Mat3, Mat3, Mat3], ...]
    base: Vec
    offsets: tuple[Vec, ...]
    end: Mat3


@dataclasses.dataclass(frozen=True)
class FlowSpec:
    """One generation kernel's structure.

    Attributes:
        m: Joints.
        n: Subsystems (points).
        l: Task coordinates per point (2, 3 or 6).
        kinematics: ``planar`` (the sinusoidal form of a planar arm or a Fig. 5 network),
            ``chain`` (positions of a revolute chain) or ``pose`` (a chain's pose coordinates,
            the pose error of :mod:`vanet.generation.pose`).
        coefficients: ``planar``: (n, m) C [m], point i = Σ_k C_ik (cos φ_k, sin φ_k).
        angle_links: ``planar`` with l = 3: each point's link (0-based) whose angle is its third
            coordinate; None for positions.
        chain: ``chain`` and ``pose``: the geometry.
        links: (n,) each point's link (0-based).
        at: (n,) each point's fraction along its link.
        ends: (n,) ``pose``: the point's frame is the chain's end frame (the end-effector).
        lo: (m,) θ_min of the output function (24) [rad].
        half: (m,) r/2 of the output function [rad].
        anchored: (n, l) the target coordinate is the planner's fixed one (goal, initial point,
            base); otherwise it is the point's current coordinate (a pose planner's free part).
        inverse: (n,) the planner's weights follow the inverse-distance schedule.
        optional: (n,) the point need not reach its target for convergence.
        solver: The solver's constants (:class:`vanet.generation.solver.SolverConfig` fields).
        integrator: The step: an integrator's name, or ``equilibrium``.
        decrease: The acceptance margin on V of the integrator (Armijo's fraction; 0: none).
        growth: ``equilibrium``: the step's growth after an accepted try (its square shrinks it
            after a rejected one).
        codes: The status codes (converged, stationary, local minimum, max steps, running).
        blocked: :data:`vanet.generation.flow.BLOCKED`.
        chunk: Iterations per kernel call.
    """

    m: int
    n: int
    l: int
    kinematics: str
    coefficients: tuple[Vec, ...] | None
    angle_links: tuple[int, ...] | None
    chain: ChainGeometry | None
    links: tuple[int, ...]
    at: Vec
    ends: tuple[bool, ...]
    lo: Vec
    half: Vec
    anchored: tuple[tuple[bool, ...], ...]
    inverse: tuple[bool, ...]
    optional: tuple[bool, ...]
    solver: tuple[tuple[str, Any], ...]
    integrator: str
    decrease: float
    growth: float
    codes: tuple[int, int, int, int, int]
    blocked: float
    chunk: int = 1

    def option(self, name: str) -> Any:
        """The solver constant ``name``."""
        return dict(self.solver)[name]

    def describe(self) -> dict:
        """The spec as JSON-able data (the cache key's structure)."""
        return dataclasses.asdict(self)

    @property
    def point_width(self) -> int:
        """The recorded floats of a point in a kernel's row: l, or (p, R) = 12 on pose coordinates."""
        return 12 if self.kinematics == "pose" else self.l

    @property
    def anchor_width(self) -> int:
        """The floats of a point's anchor input: l, and on pose coordinates R* (9) after them."""
        return self.l + 9 if self.kinematics == "pose" else self.l
