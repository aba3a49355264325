"""What a generation run adds for spatial arms: pose errors, 3-D pictures and the timed trajectory.

Used by :mod:`vanet.app.recipes.generate_recipe` (docs/spatial.md): the checks of a config on a spatial arm
(:func:`check`: obstacles, planners, ``timing``, ``retry``), the ``timing`` section's schema
(:class:`TimingConfig`), the time law of a generated path (:func:`timed`, TOPP-RA through
:mod:`vanet.timing.topp`) and its files (``joint_trajectory.json`` shaped as a ROS ``JointTrajectory``,
``joint_trajectory.csv`` and the arrays ``t``, ``theta_t``, ``dtheta_t``, ``ddtheta_t`` of
``trajectory.npz``), and the 3-D stick figure and GIF (:mod:`vanet.viz.spatial_plots`).
"""

from __future__ import annotations

import dataclasses
import importlib.util
import math
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np
import torch

from vanet.arms import rotations
from vanet.errors import ArgumentError, ParameterError
from vanet.planning.base_planner import POSE_DIM
from vanet.planning.obstacles import Box3D, Capsule3D, Sphere
from vanet.planning.planners import build_planner
from vanet.timing.export import write_csv, write_json
from vanet.timing.topp import TimedTrajectory, time_parameterise

#: The largest number of grid intervals per path interval a config may ask for.
MAX_SUBDIVIDE = 1000


def _values(x: float | tuple[float, ...]) -> tuple[float, ...]:
    return x if isinstance(x, tuple) else (x,)


@dataclasses.dataclass(frozen=True)
class TimingConfig:
    """The ``timing`` section: the time-optimal law of the generated path (:mod:`vanet.timing.topp`).

    TOPP-RA (the ``toppra`` package, the optional extra ``[timing]``) times the path from rest to
    rest under |θ̇_j| <= v_j and |θ̈_j| <= a_j, checked at every sample.

    Attributes:
        acceleration: a [rad/s²]: one value for every joint or one per joint (URDFs give none).
        velocity: v [rad/s]: one value or one per joint; default the URDF's ``<limit velocity>``.
        subdivide: TOPP-RA grid intervals per interval of the path (the samples are the grid).
        dt: Sample on a uniform clock of this step [s] instead of at the grid points.
        margin: On a uniform clock TOPP-RA runs with the limits times (1 - margin) (between grid
            points it guarantees nothing); every sample is checked against the true limits.
    """

    acceleration: float | tuple[float, ...]
    velocity: float | tuple[float, ...] | None = None
    subdivide: int = 4
    dt: float | None = None
    margin: float = 0.05

    def check(self) -> None:
        """Positive finite limits, a sensible grid and clock, and toppra installed."""
        for name in ("acceleration", "velocity"):
            values = getattr(self, name)
            if values is not None and (
                not values or any(not (math.isfinite(v) and v > 0) for v in _values(values))
            ):
                raise ParameterError(
                    f"{name}: limits must be finite and > 0 [rad/s, rad/s²], got {values!r}"
                )
        if not 1 <= self.subdivide <= MAX_SUBDIVIDE:
            raise ParameterError(
                f"subdivide: must be in [1, {MAX_SUBDIVIDE}], got {self.subdivide}"
            )
        if self.dt is not None and not (math.isfinite(self.dt) and self.dt > 0):
            raise ParameterError(f"dt: must be > 0 [s], got {self.dt}")
        if not 0 <= self.margin < 1:
            raise ParameterError(f"margin: must be in [0, 1), got {self.margin}")
        if importlib.util.find_spec("toppra") is None:
            raise ParameterError(
                "timed trajectories need toppra, an optional extra: pip install 'vanet[timing]'"
            )

    def limits(self, arm: Any) -> tuple[torch.Tensor, torch.Tensor]:
        """Velocity [rad/s] and acceleration [rad/s²] limits of the ``arm``'s joints.

        Each (m,) symmetric, or (m, 2) (min, max) as the URDF gives velocities.

        Raises:
            ValueError: A limit list of the wrong length, or no velocity limit for a joint
                (neither the config nor the URDF gives one), naming the key.
        """
        m = arm.n_joints
        out = []
        for name in ("velocity", "acceleration"):
            values = getattr(self, name)
            if values is None:  # the URDF's <limit velocity>
                urdf = getattr(arm, "velocity_limits", None)
                lim = None if urdf is None else urdf()  # (m, 2) (min, max)
                if lim is None or not bool(torch.isfinite(lim).all()):
                    raise ParameterError(
                        "velocity: this arm's URDF gives no <limit velocity> for every joint: "
                        "give timing.velocity [rad/s]"
                    )
                out.append(lim.to(torch.float64))
                continue
            if len(_values(values)) not in (1, m):
                raise ParameterError(
                    f"{name}: expected 1 or {m} values, got {len(_values(values))}"
                )
            out.append(torch.tensor(_values(values), dtype=torch.float64).expand(m))
        return out[0], out[1]


def check(cfg: Any, arm: Any) -> None:
    """A generation config's obstacles of the arm's space, link radii, planners, pose network, timing.

    And ``generation.retry``: on pose coordinates, without obstacles, with a required point.
    """
    gen = cfg.generation
    dim, spatial = arm.task_dim, arm.frame_dim == 6
    for i, ob in enumerate(gen.obstacles):
        if isinstance(ob, Sphere | Capsule3D | Box3D) != spatial:
            space, use = (
                ("spatial", "sphere, capsule3d, box3d")
                if spatial
                else ("planar", "circle, capsule, box")
            )
            raise ParameterError(
                f"generation.obstacles[{i}]: a {ob.type!r} obstacle does not fit this {space} "
                f"arm (use {use})"
            )
    if isinstance(gen.link_radius, tuple) and len(gen.link_radius) not in (1, arm.n_joints):
        raise ParameterError(
            f"generation.link_radius: expected 1 or {arm.n_joints} values (one per link), got "
            f"{len(gen.link_radius)}"
        )
    required = []
    for i, pc in enumerate(gen.planners):
        try:
            required.append(build_planner(pc, dim, gen.obstacles, gen.field).required)
        except (ValueError, ArgumentError) as exc:
            raise ParameterError(f"generation.planners[{i}].{exc}") from exc
    if gen.retry is not None and dim != POSE_DIM:
        raise ParameterError(
            "generation.retry: it turns the orientation weights: pose coordinates only (a "
            "spatial URDF arm with orientation: true)"
        )
    if gen.retry is not None and gen.obstacles:
        raise ParameterError(
            "generation.retry: not with obstacles (its measure q sees the pose, not the clearance)"
        )
    if gen.retry is not None and not any(required):
        raise ParameterError("generation.retry: no required point (a pose goal) for its measure q")
    if dim == POSE_DIM and gen.network != "exact":
        raise ParameterError(
            "generation.network: pose coordinates use the exact kinematics (a structured network "
            "holds the links' orientations fixed: nothing to learn, docs/spatial.md)"
        )
    if cfg.timing is not None:
        if gen.goals or gen.random_goals:
            raise ParameterError(
                "timing: a timed trajectory is of one motion, not of a batch of goals"
            )
        try:
            cfg.timing.limits(arm)
        except ValueError as exc:
            raise ParameterError(f"timing.{exc}") from exc


def joint_names(arm: Any) -> tuple[str, ...]:
    """The URDF joint names of ``arm``, or ``joint1`` .. ``jointm``."""
    names = getattr(arm, "joint_names", None)
    return tuple(names) if names else tuple(f"joint{j + 1}" for j in range(arm.n_joints))


def timed(timing: TimingConfig, arm: Any, path: torch.Tensor) -> TimedTrajectory:
    """The time-optimal trajectory along ``path`` (T, m) under ``timing``'s limits.

    Raises:
        TimingError: No parameterisation, or a sample beyond a limit (:mod:`vanet.timing.topp`).
    """
    velocity, acceleration = timing.limits(arm)
    return time_parameterise(
        path,
        velocity,
        acceleration,
        arm.limits().to(torch.float64),
        joint_names(arm),
        dt=timing.dt,
        subdivide=timing.subdivide,
        margin=timing.margin,
    )


def write_timed(out: Path, traj: TimedTrajectory, arrays: dict[str, object]) -> None:
    """``joint_trajectory.json`` and ``.csv`` into ``out``; t, θ, θ̇, θ̈ into ``arrays``.

    (``trajectory.json`` is the sidecar of ``trajectory.npz``: the config of the run.)
    """
    write_json(out / "joint_trajectory.json", traj)
    write_csv(out / "joint_trajectory.csv", traj)
    arrays["t"] = traj.t
    arrays["theta_t"] = traj.position
    arrays["dtheta_t"] = traj.velocity
    arrays["ddtheta_t"] = traj.acceleration
    arrays["timing_knots"] = traj.knots
    arrays["timing_rows"] = traj.rows


def pictures(
    out: Path,
    joints: torch.Tensor,
    obstacles: Sequence,
    goals: torch.Tensor,
    turns: torch.Tensor | None,
    title: str,
) -> None:
    """``stick_figure.png`` and ``motion.gif`` of a spatial arm (:mod:`vanet.viz.spatial_plots`).

    Args:
        out: The run directory.
        joints: (T, m + 1, 3) joint 1 .. flange along the motion [m].
        obstacles: Spheres, capsules and boxes.
        goals: (g, 3) goal positions [m].
        turns: (g, 3) goal rotation vectors [rad] (NaN where a goal has no orientation), or None.
        title: The pictures' title.
    """
    from vanet.viz import spatial_plots as viz3d  # deferred: matplotlib's 3-D toolkit

    rot = None if turns is None else rotations.exp(torch.nan_to_num(turns))
    if rot is not None and turns is not None:
        rot[~torch.isfinite(turns).all(-1)] = math.nan  # no frame where no orientation
    goals_np = None if goals.shape[0] == 0 else goals.numpy()
    rot_np = None if rot is None or goals_np is None else rot.numpy()
    fig = viz3d.stick_figure_3d(joints, obstacles, goals_np, rot_np, title=title)
    fig.savefig(out / "stick_figure.png", dpi=120, bbox_inches="tight")
    import matplotlib.pyplot as plt

    plt.close(fig)
    viz3d.animation_3d(joints, out / "motion.gif", obstacles, goals_np, rot_np, title=title)


def timing_line(traj: TimedTrajectory, timing: TimingConfig, arm: Any) -> str:
    """One line: the duration, the samples and the largest fraction of each kind of limit."""
    velocity, acceleration = timing.limits(arm)
    v, a = traj.peaks(velocity, acceleration)
    return (
        f"timed: {traj.duration:.4g} s, {len(traj.t)} samples; peak |θ̇| {float(np.max(v)):.1%} "
        f"and |θ̈| {float(np.max(a)):.1%} of their limits (checked at every sample)"
    )


__all__ = [
    "TimingConfig",
    "check",
    "joint_names",
    "pictures",
    "timed",
    "timing_line",
    "write_timed",
]
