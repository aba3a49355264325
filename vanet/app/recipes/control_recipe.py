"""Control runs (``vanet control``): the config, its controller, the simulation and the run directory.

A run writes ``trajectory.npz`` (+ JSON sidecar), ``config.yaml``, ``stick_figure.png`` (a 3-D
picture for a spatial arm) and ``curves.png`` (Fig. 13's quantities and H against t) into
``runs/<name>/``. A batch (``control.goals`` or ``control.random_goals``, or several configs given
to :func:`build_batch`) writes the same files with a batch axis first in every array of
``trajectory.npz`` (runs padded with NaN after their last sample; ``samples`` says how many) and
the pictures of run 0. The control law and the simulation are :mod:`vanet.control`.

The plant is the closed-form :class:`~vanet.dynamics.planar_dynamics.PlanarDynamics` for an analytic planar arm
and :class:`~vanet.dynamics.chain_dynamics.ChainDynamics` (CRBA/RNEA of the URDF's inertials) for
``arm.backend: urdf``; gravity is g along −y for planar arms and along the base's −z for spatial
ones, or any vector in the base frame for a URDF arm.
"""

from __future__ import annotations

import functools
from collections import Counter
from collections.abc import Sequence
from pathlib import Path
from typing import Any, NamedTuple, cast

import torch

from vanet.app.recipes.control_schema import (
    F64,
    SCHEMA,
    SECTION,
    ControlConfig,
    ControlSettings,
    IntegratorConfig,
    MultiplierConfig,
    PotentialConfig,
    StopsConfig,
    SubsystemConfig,
    batch_goals,
    gravity_vector,
    plant,
)
from vanet.app.recipes.named_network import subsystem_network
from vanet.app.run_directory import run_directory
from vanet.arms.virtual import VirtualPoint
from vanet.control import (
    ControlBatch,
    Controller,
    ControlResult,
    Multiplier,
    Plant,
    Status,
    Subsystems,
    VirtualKinematics,
    simulate_batch,
)
from vanet.control.potentials import POTENTIALS
from vanet.errors import ArgumentError, ConfigError
from vanet.io import save_npz
from vanet.networks import ExactNetwork, KinematicsNetwork
from vanet.viz import planar_plots as viz


def subsystem_kinematics(
    source: str, arm: Any, points: Sequence[VirtualPoint], dynamics: Plant | None = None
) -> VirtualKinematics:
    """The subsystems' own virtual arms from ``source`` (see :class:`ControlSettings`).

    ``exact`` on a spatial URDF arm (positions) whose plant ``dynamics`` is the arm's
    :class:`~vanet.dynamics.chain_dynamics.ChainDynamics`: the points read the plant's joint frames
    (:class:`~vanet.dynamics.chain_points.ChainPoints`, the exact kinematics; the controller computes the
    frames once per state for both).
    """
    if source == "exact-network":  # the path a trained network takes: J_v^i by autograd
        return functools.partial(KinematicsNetwork.points_and_jacobian, ExactNetwork(arm, points))
    spatial = hasattr(arm, "structure") and not arm.planar and not arm.orientation
    if source == "exact" and spatial and getattr(dynamics, "arm", None) is arm:
        from vanet.dynamics.chain_points import ChainPoints  # deferred: the URDF model

        return ChainPoints(cast(Any, dynamics), points)
    return subsystem_network(source, arm, points, "control.kinematics").points_and_jacobian


class _Run(NamedTuple):
    """One run's targets, gains and start, ready to be stacked into a batch."""

    targets: torch.Tensor  # (n, l)
    weights: torch.Tensor  # (n, l)
    damping: torch.Tensor  # (n, m)
    theta0: torch.Tensor  # (m,)
    gamma_max: float
    alpha: float
    q0: float


def _runs(cfg: ControlConfig) -> list[_Run]:
    """The runs of ``cfg``: one, or one per batch goal."""
    arm = cfg.arm.build()
    theta0 = cfg.initial_posture()
    ctl = cfg.control
    start = arm.points(theta0[None], cfg.virtual_points())[0]  # (n, l)
    targets = []
    for i, s in enumerate(ctl.subsystems):
        if s.target == "hold":
            targets.append(start[i])
        elif s.target == "base":
            targets.append(torch.zeros_like(start[i]))
        else:
            targets.append(torch.tensor(s.target, dtype=F64))
    weights = torch.tensor([s.weight for s in ctl.subsystems], dtype=F64)
    damping = torch.tensor([s.damping for s in ctl.subsystems], dtype=F64)
    mult = ctl.multiplier
    one = _Run(torch.stack(targets), weights, damping, theta0, mult.gamma_max, mult.alpha, mult.q0)
    goals = batch_goals(cfg)
    if goals is None:
        return [one]
    moved = torch.tensor([not isinstance(s.target, str) for s in ctl.subsystems])
    return [one._replace(targets=torch.where(moved[:, None], g, one.targets)) for g in goals]


#: What every config of a batch must share (the runs differ in starts, goals, gains and μ).
SHARED = ("arm", "points", "potential", "kinematics", "stops", "gravity", "scaled", "integrator")


def _shared(cfg: ControlConfig) -> tuple:
    ctl = cfg.control
    return (
        cfg.arm,
        cfg.points,
        ctl.potential,
        ctl.kinematics,
        ctl.stops,
        ctl.gravity,
        ctl.multiplier.scaled,
        ctl.integrator,
    )


def build_batch(
    cfgs: ControlConfig | Sequence[ControlConfig],
) -> tuple[Controller, torch.Tensor, torch.Tensor]:
    """The batched closed loop of one or several configs: every run of every config, in order.

    The configs may differ in their starts θ(0), targets, weights, damping and multiplier
    settings (γ_max, α, q(0)); a config with ``goals`` or ``random_goals`` gives one run per goal.

    Returns:
        The controller (batched gains), θ(0) (B, m) and q(0) (B,).

    Raises:
        ConfigError: The configs differ in what they must share (:data:`SHARED`).
    """
    cfgs = [cfgs] if isinstance(cfgs, ControlConfig) else list(cfgs)
    first = cfgs[0]
    for cfg in cfgs[1:]:
        for key, a, b in zip(SHARED, _shared(first), _shared(cfg)):
            if a != b:
                raise ConfigError(
                    f"{cfg.name}: {key} differs from {first.name}'s; a batch shares {', '.join(SHARED)}"
                )
    runs = [run for cfg in cfgs for run in _runs(cfg)]
    arm = first.arm.build()
    points = first.virtual_points()
    n = len(points)
    single = len(runs) == 1

    def stack(name: str) -> torch.Tensor:
        values = [torch.as_tensor(getattr(r, name), dtype=F64) for r in runs]
        return values[0] if single else torch.stack(values)

    dynamics = plant(first)
    subsystems = Subsystems(
        subsystem_kinematics(first.control.kinematics, arm, points, dynamics),
        stack("targets"),
        stack("weights"),
        stack("damping"),
        torch.full((n,), 1.0 / n, dtype=F64),
    )
    theta0 = stack("theta0")
    ctl = first.control
    potential = POTENTIALS[ctl.potential.name](arm, theta0, ctl.potential.epsilon)
    gamma, alpha = stack("gamma_max"), stack("alpha")
    multiplier = Multiplier(
        float(gamma) if single else gamma,
        float(alpha) if single else alpha,
        ctl.multiplier.scaled,
    )
    controller = Controller(dynamics, subsystems, potential, multiplier)
    return controller, theta0.reshape(len(runs), -1), stack("q0").reshape(len(runs))


def build_controller(cfg: ControlConfig) -> tuple[Controller, torch.Tensor]:
    """The controller of a single run's config and its initial posture θ(0) (m,)."""
    if batch_goals(cfg) is not None:
        raise ConfigError(f"{cfg.name}: control.goals/random_goals make a batch (build_batch)")
    controller, theta0, _ = build_batch(cfg)
    return controller, theta0[0]


def run_batch(
    cfgs: ControlConfig | Sequence[ControlConfig], progress: bool = False
) -> ControlBatch:
    """Build the batched controller of ``cfgs`` (:func:`build_batch`) and simulate every run."""
    cfg = cfgs if isinstance(cfgs, ControlConfig) else cfgs[0]
    controller, theta0, q0 = build_batch(cfgs)
    ctl = cfg.control
    try:
        return simulate_batch(
            controller, theta0, q0, ctl.integrator.build(), ctl.options(progress=progress)
        )
    except ArgumentError as exc:  # the backend's choice, refused before any step
        if exc.argument != "backend":
            raise
        raise ConfigError(f"{cfg.name}: control.backend: {exc.reason}") from None


def run_config(cfg: ControlConfig, progress: bool = False) -> ControlResult:
    """Build the controller of a single run's ``cfg`` and simulate it."""
    if batch_goals(cfg) is not None:
        raise ConfigError(f"{cfg.name}: control.goals/random_goals make a batch (run_batch)")
    return run_batch(cfg, progress).element(0)


def _spatial(cfg: ControlConfig) -> bool:
    return not cfg.arm.build().planar if cfg.arm.backend == "urdf" else False


def write_outputs(out: Path, cfg: ControlConfig, batch: ControlBatch) -> None:
    """``trajectory.npz`` (+ JSON sidecar), the stick figure and the Fig. 13-style curves.

    A single run's arrays have no batch axis (as :meth:`ControlResult.arrays`); a batch's have
    it first, with ``status`` per run. The pictures are run 0's.
    """
    first = batch.element(0)
    arrays: dict[str, Any]
    if len(batch) == 1:
        arrays = first.arrays()
        meta = {"config": cfg, "status": first.status, "steps": first.steps}
    else:
        arrays = {**batch.arrays(), "status": [s.value for s in batch.status]}
        meta = {"config": cfg, "status": [s.value for s in batch.status]}
    meta["backend"] = batch.backend_note
    save_npz(out / "trajectory.npz", {**arrays, "backend": batch.backend}, meta)
    title = f"{cfg.name}: {first.status} at t = {float(first.t[-1]):.2f} s"
    if len(batch) > 1:
        title += f" (run 0 of {len(batch)})"
    if _spatial(cfg):
        from vanet.viz.spatial_plots import stick_figure_3d  # deferred: matplotlib's 3-D axes

        stick_figure_3d(
            first.joints, goals=first.targets, title=title, path=out / "stick_figure.png"
        )
    else:
        viz.stick_figure(
            first.joints,
            points=first.points[..., :2],
            goals=first.targets[:, :2],
            title=title,
            path=out / "stick_figure.png",
        )
    viz.control_curves({cfg.name: first}, title=cfg.name, path=out / "curves.png")


def summary(batch: ControlBatch, lines: int = 16) -> list[str]:
    """One line per run (a table for more than ``lines`` runs): status, steps, time, errors."""
    ends = batch.samples - 1
    rows = torch.arange(len(batch))
    points = batch.points[rows, ends]  # (B, n, l)
    error = torch.linalg.vector_norm(points[:, -1] - batch.targets[:, -1], dim=-1)  # (B,)
    t_end = batch.t[rows, ends]
    h0, h1 = batch.H[:, 0], batch.H[rows, ends]
    if len(batch) <= lines:
        return [
            f"[{b}] {st.value} at t = {float(t_end[b]):.3f} s after {int(batch.steps[b])} steps; "
            f"H {float(h0[b]):.4g} -> {float(h1[b]):.4g} J; "
            f"end-effector error {1000 * float(error[b]):.3g} mm"
            for b, st in enumerate(batch.status)
        ] + _compiled(batch)
    counts = Counter(st.value for st in batch.status)
    out = [f"{len(batch)} runs: " + ", ".join(f"{k} {v}" for k, v in counts.items())]
    out.append(
        f"end-effector error [mm]: median {1000 * float(error.median()):.3g}, max "
        f"{1000 * float(error.max()):.3g}; time [s]: median {float(t_end.median()):.3g}, max "
        f"{float(t_end.max()):.3g}; steps: median {int(batch.steps.median())}, max "
        f"{int(batch.steps.max())}"
    )
    for st in Status:
        if st.value in counts:
            out.append(f"{st.value}: {st.describe()}")
    return out + _compiled(batch)


def _compiled(batch: ControlBatch) -> list[str]:
    """Which backend computed the steps, and a kernel's compile time when this run compiled it."""
    lines = [f"backend: {batch.backend_note or batch.backend}"]
    if batch.compile_seconds is not None:
        lines.append(
            f"kernel compiled in {batch.compile_seconds:.1f} s of CPU (cached for later runs)"
        )
    return lines


def run(cfg: ControlConfig, out: Path, progress: bool = False) -> ControlBatch:
    """Simulate ``cfg`` (one run or its batch) and write the run directory ``out``.

    Nothing is left in ``out`` when the simulation fails (e.g. diverges).
    """
    from vanet.viz import tb_events as tblog  # deferred: TensorBoard is slow to import

    with run_directory(out, cfg) as stage:
        batch = run_batch(cfg, progress=progress)
        write_outputs(stage, cfg, batch)
        tblog.control(stage / "tb", batch.element(0), cfg.virtual_points(), cfg.arm.n_joints)
    return batch


__all__ = [
    "SCHEMA",
    "SECTION",
    "SHARED",
    "ControlConfig",
    "ControlSettings",
    "IntegratorConfig",
    "MultiplierConfig",
    "PotentialConfig",
    "StopsConfig",
    "SubsystemConfig",
    "batch_goals",
    "build_batch",
    "build_controller",
    "gravity_vector",
    "plant",
    "run",
    "run_batch",
    "run_config",
    "subsystem_kinematics",
    "summary",
    "write_outputs",
]
