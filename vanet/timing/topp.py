r"""Timed trajectories: a generated joint path θ(s) parameterised in time under joint limits.

The generation mode's path is indexed by the flow variable s, not by time. This module gives it a
time law t ↦ θ(t) that a robot can follow: the time-optimal one under joint velocity and
acceleration limits (TOPP-RA: Pham & Pham, IEEE T-RO 2018, through the ``toppra`` package, the
``[timing]`` extra), starting and ending at rest.

1. The path rows that move (consecutive duplicates dropped) are the knots of a C² cubic spline
   θ(σ) in the joint-space chord length σ = Σ |Δθ| [rad] (``toppra.SplineInterpolator``), so
   θ(σ_k) is the k-th generated row.
2. Each knot interval is split into ``subdivide`` equal parts: the grid of TOPP-RA, which keeps
   |θ'(σ_i) σ̇_i| <= v and, with its interpolation scheme, |θ''(σ) σ̇² + θ'(σ) σ̈| <= a at both ends
   of every interval (σ̈ constant within an interval).
3. The samples are the grid points, at t_{i+1} = t_i + 2 Δσ_i / (σ̇_i + σ̇_{i+1}): the limits hold at
   every sample up to the solver's tolerance, and the knots' samples are the generated rows.
   TOPP-RA's σ̇² and σ̈ agree only to its tolerance on σ̇² (~1e-8); where Δσ is small (near the
   final stop) the σ̈ = Δσ̇²/2Δσ that keeps times, velocities and accelerations consistent can then
   exceed a limit by ~1e-5 relative. Exactly when every excess is within what that disagreement
   explains, the whole law is slowed down uniformly (t → κ t, κ - 1 ~ 1e-6) to hold the limits.
   Between grid points TOPP-RA guarantees nothing; sampled on a uniform clock (``dt``) the
   acceleration can exceed the limit by several per cent mid-interval, so a uniform clock runs
   TOPP-RA with the limits lowered by ``margin`` and checks every sample against the true limits.

Positions between knots come from the spline; they are checked against the joint limits too.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Sequence

import numpy as np
import torch

from vanet.errors import VanetError

#: Relative excess over a limit that a sample may show: TOPP-RA's LP tolerance (seen ~1e-8).
TOLERANCE = 1e-6


class TimingError(VanetError):
    """A path cannot be timed as asked (bad limits, toppra missing or failing, limits exceeded)."""


@dataclasses.dataclass(frozen=True)
class TimedTrajectory:
    """Joint positions, velocities and accelerations at sample times, starting and ending at rest.

    With N samples and m joints:

    Attributes:
        joint_names: The m joint names.
        t: (N,) time from the start [s], increasing from 0.
        position: (N, m) θ [rad].
        velocity: (N, m) θ̇ [rad/s].
        acceleration: (N, m) θ̈ [rad/s²] (of the interval that starts at the sample; the last
            sample's is that of the last interval).
        knots: Indices of the samples that are rows of the generated path (empty on a uniform
            clock, whose samples fall between them).
        rows: The generated path's row of each knot.
    """

    joint_names: tuple[str, ...]
    t: np.ndarray
    position: np.ndarray
    velocity: np.ndarray
    acceleration: np.ndarray
    knots: np.ndarray
    rows: np.ndarray

    @property
    def duration(self) -> float:
        """The time from the first sample to the last [s]."""
        return float(self.t[-1] - self.t[0])

    def peaks(self, velocity_limits, acceleration_limits) -> tuple[np.ndarray, np.ndarray]:
        """Each joint's largest |θ̇| and |θ̈| over the samples as a fraction of its limit, (m,) each.

        Limits as :func:`time_parameterise` takes them; a fraction <= 1 holds the limit.
        """
        m = self.position.shape[1]
        v, a = (
            _limits(velocity_limits, m, "velocity"),
            _limits(acceleration_limits, m, "acceleration"),
        )
        return _ratio(self.velocity, v).max(0), _ratio(self.acceleration, a).max(0)


def _ratio(x: np.ndarray, lim: np.ndarray) -> np.ndarray:
    """|x| over the limit on its side, (N, m)."""
    return np.where(x >= 0, x / lim[:, 1], x / lim[:, 0])


def _limits(values, m: int, name: str) -> np.ndarray:
    """Limits as (m, 2) (min, max): from a scalar, (m,) symmetric values or (m, 2)."""
    if isinstance(values, torch.Tensor):
        values = values.detach().cpu().numpy()
    lim = np.asarray(values, dtype=float)
    if lim.ndim == 0:
        lim = np.full(m, float(lim))
    if lim.ndim == 1:
        lim = np.stack((-lim, lim), -1)
    if lim.shape != (m, 2):
        raise TimingError(
            f"{name} limits: expected a value, {m} values or ({m}, 2), got {lim.shape}"
        )
    if not np.isfinite(lim).all() or not ((lim[:, 0] < 0) & (lim[:, 1] > 0)).all():
        raise TimingError(f"{name} limits: need finite min < 0 < max per joint, got {lim.tolist()}")
    return lim


def _grid(knots: np.ndarray, subdivide: int) -> tuple[np.ndarray, np.ndarray]:
    """Grid points splitting every knot interval into ``subdivide`` parts, and the knots' indices."""
    steps = np.arange(subdivide) / subdivide
    inner = knots[:-1, None] + steps * np.diff(knots)[:, None]
    grid = np.concatenate((inner.reshape(-1), knots[-1:]))
    return grid, np.arange(len(knots)) * subdivide


def time_parameterise(
    path,
    velocity_limits,
    acceleration_limits,
    position_limits=None,
    joint_names: Sequence[str] | None = None,
    dt: float | None = None,
    subdivide: int = 4,
    margin: float = 0.05,
) -> TimedTrajectory:
    """The time-optimal trajectory along a joint path under velocity and acceleration limits.

    Args:
        path: (T, m) joint path [rad], e.g. ``trajectory.theta[0]`` of a generated motion (B = 1).
        velocity_limits: [rad/s] a scalar, (m,) symmetric or (m, 2) (min, max), e.g.
            ``ChainArm.velocity_limits()`` (the URDF's ``<limit velocity>``).
        acceleration_limits: [rad/s²], as ``velocity_limits`` (URDFs have none: give them).
        position_limits: (m, 2) joint limits [rad] that every sample must respect, or None.
        joint_names: The joints' names (default ``joint1`` .. ``jointm``).
        dt: Sample on a uniform clock of this step [s] instead of at the grid points.
        subdivide: Grid points per knot interval (>= 1).
        margin: On a uniform clock, TOPP-RA runs with the limits times (1 - margin).

    Returns:
        The :class:`TimedTrajectory`.

    Raises:
        TimingError: Bad limits or path, toppra missing, no parameterisation, or a sample beyond
            a limit by more than :data:`TOLERANCE` (relative).
    """
    try:
        import toppra
        import toppra.algorithm
        import toppra.constraint
    except ImportError as exc:  # pragma: no cover - toppra is in the test extra
        raise TimingError("timed trajectories need toppra: pip install 'vanet[timing]'") from exc
    q = path.detach().cpu().numpy() if isinstance(path, torch.Tensor) else np.asarray(path, float)
    if q.ndim != 2 or q.shape[0] < 1 or not np.isfinite(q).all():
        raise TimingError(f"path: expected a finite (T, m) joint path, got shape {q.shape}")
    m = q.shape[1]
    names = (
        tuple(joint_names) if joint_names is not None else tuple(f"joint{j + 1}" for j in range(m))
    )
    if len(names) != m:
        raise TimingError(f"joint_names: expected {m} names, got {len(names)}")
    vel, acc = (
        _limits(velocity_limits, m, "velocity"),
        _limits(acceleration_limits, m, "acceleration"),
    )
    if subdivide < 1 or not 0 <= margin < 1 or (dt is not None and not dt > 0):
        raise TimingError(
            f"need subdivide >= 1, 0 <= margin < 1, dt > 0; got {subdivide}, {margin}, {dt}"
        )
    step = np.linalg.norm(np.diff(q, axis=0), axis=1)
    rows = np.concatenate(([0], 1 + np.nonzero(step > 1e-12)[0]))  # the rows that move
    knots = np.concatenate(([0.0], np.cumsum(step[rows[1:] - 1])))
    if len(rows) < 2:  # nothing moves: one sample at rest
        zero = np.zeros((1, m))
        return TimedTrajectory(names, np.zeros(1), q[:1], zero, zero, np.zeros(1, int), rows[:1])
    spline = toppra.SplineInterpolator(knots, q[rows])
    grid, at_knots = _grid(knots, subdivide)
    scale = 1.0 if dt is None else 1.0 - margin
    constraints = [
        toppra.constraint.JointVelocityConstraint(scale * vel),
        toppra.constraint.JointAccelerationConstraint(scale * acc),
    ]
    algo = toppra.algorithm.TOPPRA(
        constraints, spline, gridpoints=grid, parametrizer="ParametrizeConstAccel"
    )
    timed = algo.compute_trajectory(0.0, 0.0)
    if timed is None:
        raise TimingError(f"toppra found no parameterisation ({algo.problem_data.return_code})")
    if dt is None:
        sd = np.clip(algo.problem_data.sd_vec, 0.0, None)  # σ̇ at the grid points
        ds = np.diff(grid)
        t = np.concatenate(([0.0], np.cumsum(2 * ds / (sd[:-1] + sd[1:]))))
        u = np.diff(sd**2) / (2 * ds)  # σ̈ of each interval
        d1, d2 = spline(grid, 1), spline(grid, 2)
        pos, vel_s = spline(grid), d1 * sd[:, None]
        acc_start = d2[:-1] * sd[:-1, None] ** 2 + d1[:-1] * u[:, None]
        acc_end = d2[1:] * sd[1:, None] ** 2 + d1[1:] * u[:, None]
        checked = np.concatenate((acc_start, acc_end))  # both ends of every interval
        # what TOPP-RA's σ̇²/σ̈ disagreement explains of an excess (module docstring, point 3)
        res = np.abs(np.diff(sd**2) - 2 * ds * algo.problem_data.sdd_vec)[:, None]
        du = res / (2 * ds)[:, None]  # |σ̈ − TOPP-RA's σ̈| per interval
        slack_start = np.abs(d1[:-1]) * du
        slack_end = np.abs(d2[1:]) * res + np.abs(d1[1:]) * du
        kappa = _dilation(checked, acc, np.concatenate((slack_start, slack_end)))
        t, vel_s = kappa * t, vel_s / kappa
        acc_start, checked = acc_start / kappa**2, checked / kappa**2
        acc_s = np.concatenate((acc_start, acc_end[-1:] / kappa**2))
        out = TimedTrajectory(names, t, pos, vel_s, acc_s, at_knots, rows)
    else:
        t = np.arange(0.0, timed.duration, dt)
        t = np.concatenate((t, [timed.duration])) if timed.duration - t[-1] > 1e-12 else t
        pos, vel_s, acc_s = timed(t), timed(t, 1), timed(t, 2)
        checked = acc_s
        out = TimedTrajectory(names, t, pos, vel_s, acc_s, np.zeros(0, int), np.zeros(0, int))
    _check(out, vel, checked, acc, position_limits)
    return out


def _dilation(acc_values: np.ndarray, lim: np.ndarray, slack: np.ndarray) -> float:
    """The time dilation κ >= 1 that brings the accelerations within their limits, or 1.

    κ > 1 only where every excess over a limit is within ``slack`` (absolute, (N, m)): the part
    that TOPP-RA's own tolerance explains. Dilating t -> κ t scales θ̇ by 1/κ and θ̈ by 1/κ², so
    the law stays consistent along the same path. An excess beyond the slack is left for the
    check to refuse.
    """
    side = np.where(acc_values >= 0, lim[None, :, 1], -lim[None, :, 0])
    excess = np.abs(acc_values) - side
    if excess.max() <= 0 or (excess > slack + TOLERANCE * side).any():
        return 1.0
    return float(np.sqrt((np.abs(acc_values) / side).max()))


def _check(out: TimedTrajectory, vel, acc_values, acc, position_limits) -> None:
    """Refuse a trajectory with a sample beyond a limit by more than TOLERANCE."""
    names = out.joint_names
    for what, values, lim in (("velocity", out.velocity, vel), ("acceleration", acc_values, acc)):
        ratio = _ratio(values, lim)
        if ratio.max() > 1 + TOLERANCE:
            i, j = np.unravel_index(ratio.argmax(), ratio.shape)
            raise TimingError(
                f"{what} of {names[j]} reaches {ratio[i, j]:.4f} x its limit at a sample: use more "
                "grid points (subdivide) or a larger margin"
            )
    if position_limits is not None:
        if isinstance(position_limits, torch.Tensor):
            position_limits = position_limits.detach().cpu().numpy()
        lim = np.asarray(position_limits, dtype=float)
        over = np.maximum(lim[:, 0] - out.position, out.position - lim[:, 1])
        if over.max() > 0:
            i, j = np.unravel_index(over.argmax(), over.shape)
            raise TimingError(
                f"position of {names[j]} leaves its limits by {over[i, j]:.3g} rad between two "
                "rows of the path (the spline overshoots): generate with a margin to the limits"
            )
