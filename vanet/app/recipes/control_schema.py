"""The schema of ``vanet control``'s configs and what a config's plant and goals are.

:class:`ControlConfig` is the scene plus the ``control:`` section; :func:`plant` builds the plant
it names (checked when the config is read), :func:`batch_goals` its batch. The run itself is
:mod:`vanet.app.recipes.control_recipe`.
"""

from __future__ import annotations

import dataclasses
import math
from typing import ClassVar, Literal

import torch

from vanet.app.config import SceneConfig, built, check_scene
from vanet.app.config_sources import PathKey
from vanet.control import BACKENDS, ControlOptions, Multiplier, Plant
from vanet.control.potentials import POTENTIALS
from vanet.dynamics.planar_dynamics import STANDARD_GRAVITY, JointStops, PlanarDynamics
from vanet.errors import ParameterError
from vanet.integrators import ODE_INTEGRATORS, EmbeddedRK, ODEIntegrator, Rosenbrock
from vanet.limits import MAX_COUNT

F64 = torch.float64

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
            raise ParameterError(f"weight: every w_j must be > 0, got {list(self.weight)}")
        if not all(b >= 0 for b in self.damping):
            raise ParameterError(f"damping: every B_jj must be >= 0, got {list(self.damping)}")


@dataclasses.dataclass(frozen=True)
class PotentialConfig:
    """The potential Q: ``name`` in :data:`vanet.control.potentials.POTENTIALS` and its ε."""

    name: str = "constant"
    epsilon: float = 1.0

    def check(self) -> None:
        """A registered name and ε > 0."""
        if self.name not in POTENTIALS:
            raise ParameterError(
                f"name: unknown potential {self.name!r} (known: {', '.join(POTENTIALS)})"
            )
        if not self.epsilon > 0:
            raise ParameterError(f"epsilon: must be > 0 (Q > 0), got {self.epsilon}")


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
    """Stops at the joint limits (:class:`vanet.dynamics.planar_dynamics.JointStops`): k [N m/rad], c [N m s/rad²].

    The stops check their parameters when :class:`ControlConfig` builds the plant.
    """

    stiffness: float = 2.0e3
    damping: float = 200.0


@dataclasses.dataclass(frozen=True)
class IntegratorConfig:
    """The integrator: ``name`` in :data:`vanet.integrators.ODE_INTEGRATORS`, its first step, tolerances."""

    name: str = "rodas4"
    dt: float = 0.001
    rtol: float = 1e-6
    atol: float = 1e-8

    def check(self) -> None:
        """A registered name; the integrator checks dt and the tolerances."""
        if self.name not in ODE_INTEGRATORS:
            raise ParameterError(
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
        gravity: g [m/s²] along −y for a planar arm (the vertical plane; 0 for the horizontal
            one), along the base's −z for a spatial URDF chain; or, for a URDF arm, the vector of
            gravity's acceleration in the base frame [m/s²].
        stops: Mechanical stops at the joint limits (vanet's option, not the paper's: ``{}`` for
            the defaults); ``null``, the default, is the paper's plant (27): the joints turn freely.
        kinematics: Where each subsystem gets X_v^i and J_v^i: ``exact`` (the analytic kinematics;
            on a spatial URDF arm read off the plant's joint frames, :class:`vanet.dynamics.chain_points.ChainPoints`),
            ``exact-network`` (the exact kinematics as a network, J_v^i by autograd: the path a
            trained network takes) or the path of a training checkpoint (relative to the config's
            file) holding every point (its outputs, J_v^i = its input gradient by autograd).
        integrator: The ODE integrator.
        t_final: Final time [s] (the time cap of every run).
        record_dt: Sampling interval of the outputs [s].
        rest_velocity: A run ends at rest when max |θ̇_j| [rad/s] ...
        rest_delta: ... and |δ| [N m] are below these.
        goal_tolerance: At rest, a run is ``at_goal`` when the last subsystem's point is this
            close to its target [m], else ``at_rest_elsewhere``.
        goals: A batch: each goal replaces the target of every subsystem that gives coordinates
            (one run each).
        random_goals: A batch of this many goals, the last point's positions at postures drawn
            uniformly within the joint limits (so every goal is reachable).
        seed: Seed of ``random_goals``.
        backend: How the steps are computed: ``eager`` (the reference loop), ``compiled`` (a
            compiled kernel of the whole step, from the per-user cache or compiled first: tens of
            seconds of CPU once per arm and setting) or ``auto`` (the default: the kernel when the
            cache holds one, else eager, compiling on the way only when the run would repay it);
            :class:`vanet.control.ControlOptions`, ``docs/kernels.md``. The trajectories of the
            two agree to rounding; the summary and ``trajectory.npz`` say which ran.
        compile: Replaced by ``backend``; refused with a hint.
    """

    PATHS: ClassVar[dict[str, PathKey]] = {"kinematics": PathKey(words=("exact", "exact-network"))}

    subsystems: tuple[SubsystemConfig, ...] = ()
    potential: PotentialConfig = PotentialConfig()
    multiplier: MultiplierConfig = MultiplierConfig()
    gravity: float | tuple[float, float, float] = STANDARD_GRAVITY
    stops: StopsConfig | None = None
    kinematics: str = "exact"
    integrator: IntegratorConfig = IntegratorConfig()
    t_final: float = 30.0
    record_dt: float = 0.01
    rest_velocity: float = 1e-4
    rest_delta: float = 1e-4
    goal_tolerance: float = 1e-3
    goals: tuple[tuple[float, ...], ...] = ()
    random_goals: int = 0
    seed: int = 0
    backend: str = "auto"
    compile: bool | None = None

    def options(self, progress: bool = False) -> ControlOptions:
        """The simulation's options (:class:`vanet.control.ControlOptions`) of this section."""
        return ControlOptions(
            t_final=self.t_final,
            record_dt=self.record_dt,
            rest_velocity=self.rest_velocity,
            rest_delta=self.rest_delta,
            goal_tolerance=self.goal_tolerance,
            backend=self.backend,
            progress=progress,
        )

    def check(self) -> None:
        """Positive times and tolerances, one batch source (the plant checks gravity, stops)."""
        if self.compile is not None:
            raise ParameterError(
                "compile: replaced by control.backend (eager | compiled | auto): write "
                f"backend: {'compiled' if self.compile else 'eager'}"
            )
        if self.backend not in BACKENDS:
            raise ParameterError(
                f"backend: expected one of {', '.join(BACKENDS)}, got {self.backend!r}"
            )
        for key in ("t_final", "record_dt", "rest_velocity", "rest_delta", "goal_tolerance"):
            if not getattr(self, key) > 0:
                raise ParameterError(f"{key}: must be > 0, got {getattr(self, key)}")
        if self.t_final / self.record_dt > MAX_COUNT:
            raise ParameterError(f"record_dt: t_final / record_dt exceeds {MAX_COUNT:.0e} samples")
        integrator = ODE_INTEGRATORS.get(self.integrator.name)
        fixed = integrator is not None and not issubclass(integrator, (EmbeddedRK, Rosenbrock))
        if fixed and self.t_final / self.integrator.dt > MAX_COUNT:
            raise ParameterError(f"integrator.dt: t_final / dt exceeds {MAX_COUNT:.0e} steps")
        if self.random_goals > MAX_COUNT:
            raise ParameterError(f"random_goals: at most {MAX_COUNT:.0e}, got {self.random_goals}")
        if self.goals and self.random_goals:
            raise ParameterError("goals: give goals or random_goals, not both")
        if self.random_goals < 0:
            raise ParameterError(f"random_goals: must be >= 0, got {self.random_goals}")
        if not isinstance(self.gravity, float) and not all(math.isfinite(g) for g in self.gravity):
            raise ParameterError(f"gravity: expected finite numbers, got {list(self.gravity)}")


@dataclasses.dataclass(frozen=True)
class ControlConfig(SceneConfig):
    """Top-level schema of ``vanet control`` (Sec. IV): the scene plus the ``control:`` section."""

    control: ControlSettings = ControlSettings()

    def check(self) -> None:
        """The scene, and subsystem sizes matching the points, the joints and the task space."""
        check_scene(self)
        ctl = self.control
        arm = self.arm.build()
        if self.arm.backend == "urdf" and not arm.planar and self.arm.orientation:
            raise ParameterError(
                "arm.orientation: control on a spatial chain takes positions (l = 3); "
                "differences of rotation vectors are no rotation error (docs/spatial.md)"
            )
        if self.arm.backend == "analytic" and not isinstance(ctl.gravity, float):
            raise ParameterError(
                "control.gravity: a vector needs a URDF arm; a planar arm takes g along -y"
            )
        subs = ctl.subsystems
        if len(subs) != len(self.points):
            raise ParameterError(
                f"control.subsystems: {len(subs)} given for {len(self.points)} points (one each)"
            )
        m, l = self.arm.n_joints, arm.task_dim
        for i, s in enumerate(subs):
            key = f"control.subsystems[{i}]"
            if not isinstance(s.target, str) and len(s.target) != l:
                raise ParameterError(f"{key}.target: expected {l} coordinates, got {len(s.target)}")
            if len(s.weight) != l:
                raise ParameterError(f"{key}.weight: expected {l} values, got {len(s.weight)}")
            if len(s.damping) != m:
                raise ParameterError(f"{key}.damping: expected {m} values, got {len(s.damping)}")
        for i, g in enumerate(ctl.goals):
            if len(g) != l:
                raise ParameterError(f"control.goals[{i}]: expected {l} coordinates, got {len(g)}")
        if (ctl.goals or ctl.random_goals) and all(isinstance(s.target, str) for s in subs):
            raise ParameterError(
                "control.goals: no subsystem has a coordinate target for the batch to replace"
            )
        plant(self)  # the stops and the plant check their parameters
        built(
            POTENTIALS[ctl.potential.name],
            arm,
            self.initial_posture(),
            1.0,
            key="control.potential",
        )


#: The schema of this command's configs.
SCHEMA = ControlConfig


def gravity_vector(cfg: ControlConfig) -> tuple[float, float, float]:
    """Gravity's acceleration in the base frame [m/s²] (see :class:`ControlSettings`)."""
    g = cfg.control.gravity
    if not isinstance(g, float):
        return g
    if not g >= 0:
        raise ParameterError(f"control.gravity: must be >= 0 (a magnitude), got {g}")
    return (0.0, -g, 0.0) if cfg.arm.build().planar else (0.0, 0.0, -g)


def plant(cfg: ControlConfig) -> Plant:
    """The plant (27) of ``cfg``: the arm's dynamics, gravity and the joint stops."""
    arm = cfg.arm.build()
    ctl = cfg.control
    stops = None
    if ctl.stops is not None:
        stops = built(
            JointStops, arm.limits(), ctl.stops.stiffness, ctl.stops.damping, key="control.stops"
        )
    if cfg.arm.backend == "analytic":
        return built(PlanarDynamics, arm, ctl.gravity, stops, key="control")
    from vanet.dynamics.chain_dynamics import ChainDynamics  # deferred: the URDF model

    if cfg.arm.urdf is None:
        raise ParameterError("arm.urdf: a URDF arm needs the path of its URDF file")
    return ChainDynamics.from_urdf(cfg.arm.urdf, arm, gravity_vector(cfg), stops)


def batch_goals(cfg: ControlConfig) -> torch.Tensor | None:
    """(B, l) goals of a batch run, or None for a single run (see :class:`ControlSettings`)."""
    ctl = cfg.control
    if ctl.goals:
        return torch.tensor(ctl.goals, dtype=F64)
    if ctl.random_goals:
        arm = cfg.arm.build()
        rng = torch.Generator().manual_seed(ctl.seed)
        lims = arm.limits().to(F64)
        u = torch.rand(ctl.random_goals, arm.n_joints, generator=rng, dtype=F64)
        theta = lims[:, 0] + u * (lims[:, 1] - lims[:, 0])
        return arm.points(theta, [cfg.virtual_points()[-1]])[:, 0]
    return None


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
    "batch_goals",
    "gravity_vector",
    "plant",
]
