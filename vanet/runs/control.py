"""Control runs (``vanet control``): the config, its controller, the simulation and the run directory.

A run writes ``trajectory.npz`` (+ JSON sidecar), ``config.yaml``, ``stick_figure.png`` and
``curves.png`` (Fig. 13's quantities and H against t) into ``runs/<name>/``. The control law and the
simulation are :mod:`vanet.control`.
"""

from __future__ import annotations

import dataclasses
import functools
from collections.abc import Sequence
from pathlib import Path
from typing import Literal

import torch

from vanet import viz
from vanet.arms.planar import PlanarArm
from vanet.config import SceneConfig, built, check_scene
from vanet.control import (
    Controller,
    ControlResult,
    Multiplier,
    Subsystems,
    VirtualKinematics,
    simulate,
)
from vanet.dynamics import JointStops, PlanarDynamics
from vanet.integrators import ODE_INTEGRATORS, EmbeddedRK, ODEIntegrator
from vanet.io import run_directory, save_npz
from vanet.limits import MAX_COUNT
from vanet.networks import ExactNetwork, KinematicsNetwork
from vanet.potentials import POTENTIALS
from vanet.runs.common import subsystem_network
from vanet.virtual import VirtualPoint

#: The config section this command reads (``vanet info`` picks the schema by it).
SECTION = "control"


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
        """The :class:`~vanet.control.Multiplier` checks γ_max and α."""
        built(self.build)

    def build(self) -> Multiplier:
        """The :class:`Multiplier`."""
        return Multiplier(self.gamma_max, self.alpha, self.scaled)


@dataclasses.dataclass(frozen=True)
class StopsConfig:
    """Stops at the joint limits (:class:`vanet.dynamics.JointStops`): k [N m/rad], c [N m s/rad²].

    The stops check their parameters when :class:`ControlConfig` builds the plant.
    """

    stiffness: float = 2.0e3
    damping: float = 200.0


@dataclasses.dataclass(frozen=True)
class IntegratorConfig:
    """The integrator: ``name`` in :data:`vanet.integrators.ODE_INTEGRATORS`, its first step, tolerances."""

    name: str = "dopri5"
    dt: float = 0.001
    rtol: float = 1e-6
    atol: float = 1e-8

    def check(self) -> None:
        """A registered name; the integrator checks dt and the tolerances."""
        if self.name not in ODE_INTEGRATORS:
            raise ValueError(
                f"name: unknown integrator {self.name!r} (known: {', '.join(ODE_INTEGRATORS)})"
            )
        built(self.build)

    def build(self) -> ODEIntegrator:
        """The integrator."""
        return ODE_INTEGRATORS[self.name](self.dt, self.rtol, self.atol)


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
    stops: StopsConfig | None = StopsConfig()
    kinematics: str = "exact"
    integrator: IntegratorConfig = IntegratorConfig()
    t_final: float = 30.0
    record_dt: float = 0.01
    rest_velocity: float = 1e-4
    rest_delta: float = 1e-4

    def check(self) -> None:
        """Positive times and tolerances (the plant checks gravity and the stops)."""
        for key in ("t_final", "record_dt", "rest_velocity", "rest_delta"):
            if not getattr(self, key) > 0:
                raise ValueError(f"{key}: must be > 0, got {getattr(self, key)}")
        if self.t_final / self.record_dt > MAX_COUNT:
            raise ValueError(f"record_dt: t_final / record_dt exceeds {MAX_COUNT:.0e} samples")
        fixed = not issubclass(ODE_INTEGRATORS[self.integrator.name], EmbeddedRK)
        if fixed and self.t_final / self.integrator.dt > MAX_COUNT:
            raise ValueError(f"integrator.dt: t_final / dt exceeds {MAX_COUNT:.0e} steps")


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
        plant(self)  # the stops and the plant check their parameters


#: The schema of this command's configs.
SCHEMA = ControlConfig


def subsystem_kinematics(
    source: str, arm: PlanarArm, points: Sequence[VirtualPoint]
) -> VirtualKinematics:
    """The subsystems' own virtual arms from ``source`` (see :class:`ControlSettings`)."""
    if source == "exact-network":  # the path a trained network takes: J_v^i by autograd
        return functools.partial(KinematicsNetwork.points_and_jacobian, ExactNetwork(arm, points))
    return subsystem_network(source, arm, points, "control.kinematics").points_and_jacobian


def plant(cfg: ControlConfig) -> PlanarDynamics:
    """The plant (27) of ``cfg``: the arm's dynamics, gravity and the joint stops."""
    arm = cfg.arm.build()
    ctl = cfg.control
    stops = None
    if ctl.stops is not None:
        stops = built(
            JointStops, arm.limits(), ctl.stops.stiffness, ctl.stops.damping, key="control.stops"
        )
    return built(PlanarDynamics, arm, ctl.gravity, stops, key="control")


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
    return Controller(plant(cfg), subsystems, potential, ctl.multiplier.build()), theta0


def run_config(cfg: ControlConfig, progress: bool = False) -> ControlResult:
    """Build the controller of ``cfg`` and simulate it (:func:`vanet.control.simulate`)."""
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


def write_outputs(out: Path, cfg: ControlConfig, result: ControlResult) -> None:
    """``trajectory.npz`` (+ JSON sidecar), the stick figure and the Fig. 13-style curves."""
    save_npz(
        out / "trajectory.npz",
        result.arrays(),
        {"config": cfg, "status": result.status, "steps": result.steps},
    )
    viz.stick_figure(
        result.joints,
        points=result.points[..., :2],
        goals=result.targets[:, :2],
        title=f"{cfg.name}: {result.status} at t = {float(result.t[-1]):.2f} s",
        path=out / "stick_figure.png",
    )
    viz.control_curves({cfg.name: result}, title=cfg.name, path=out / "curves.png")


def run(cfg: ControlConfig, out: Path, progress: bool = False) -> ControlResult:
    """Simulate ``cfg`` (:func:`run_config`) and write the run directory ``out``.

    Nothing is left in ``out`` when the simulation fails (e.g. diverges).
    """
    from vanet import tblog  # deferred: TensorBoard is slow to import

    with run_directory(out, cfg) as stage:
        result = run_config(cfg, progress=progress)
        write_outputs(stage, cfg, result)
        tblog.control(stage / "tb", result, cfg.virtual_points(), cfg.arm.n_joints)
    return result


__all__ = [
    "SCHEMA",
    "SECTION",
    "ControlConfig",
    "ControlSettings",
    "IntegratorConfig",
    "MultiplierConfig",
    "PotentialConfig",
    "StopsConfig",
    "SubsystemConfig",
    "build_controller",
    "plant",
    "run",
    "run_config",
    "subsystem_kinematics",
    "write_outputs",
]
