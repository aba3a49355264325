r"""Potential-field end-point trajectory planning among obstacles (Sec. III-A, III-C.2, Fig. 10).

The ETP part of each subsystem "independently plans a target trajectory of its virtual end-point
based on the task environment" (Sec. III-A). For Fig. 10 the paper says only that the desired
position of each virtual end-point "is determined by a direction opposing to the obstacles, and the
one for the actual end-effector is based on a composing vector of the direction opposing to the
obstacles and the direction toward the goal ... like a kind of the artificial potential field
approach". :class:`PotentialFieldPlanner` is that planner. It is built from its own point X, its own
goal G (if it has one) and the obstacles it senses, and it is called with its own point only: it
knows nothing of the other subsystems.

Sensing: for every obstacle j the signed distance d_j(X) and the outward unit normal n_j(X) (the
gradient of the exact signed distance). Obstacles farther than the influence distance ρ0 are not
felt. The repulsion (dimensionless, the shape of Khatib's FIRAS potential) is

.. math::
    R(X) = k \sum_j \left(\frac{ρ_0}{d_j} - 1\right)_+ n_j ,

zero for d_j >= ρ0 and unbounded as d_j -> 0 (k: the repulsion gain).

A virtual end-point (no goal) plans a step of at most L along R, with a weight that grows with |R|
(the priority of points near obstacles):

.. math::
    X^* = X + L \frac{R}{\max(1, |R|)}, \qquad W = \frac{w}{L} \max(1, |R|), \qquad
    W (X^* - X) = w R .

The actual end-effector (goal G, ρ = |G - X|) composes the goal direction with the repulsion, which
fades out within ρ0 of the goal so that a goal near an obstacle stays an equilibrium (the remedy of
Ge and Cui for goals non-reachable with obstacles nearby); W follows Fig. 8's schedule:

.. math::
    X^* = G + ρ \min(1, ρ/ρ_0) R, \qquad W = w / ρ, \qquad
    W (X^* - X) = w \left[\frac{G - X}{ρ} + \min(1, ρ/ρ_0) R\right] .

Both subsystems thus push with the same units: a pull of size w toward G, a barrier w R. Far from
obstacles the end-effector's planner is exactly the ``goal`` planner with the inverse-distance
schedule, and a virtual end-point has no target of its own (X^* = X, E = 0). The generator replans
every accepted step and holds the plan fixed within it (:mod:`vanet.planning.base_planner`).

One option of the end-effector's planner is ours, beyond the paper (off by default, so the field
is the paper's; why and what it changes: ``docs/redundancy.md``):

- ``circulation`` c > 0: a tangential term beside the repulsion, c times as strong, for the
  obstacles in the end-effector's way, that turns it round them on the side facing the arm's
  base (at the task frame's origin; b = −X):

  .. math::
      C(X) = c \, k \sum_j \left(\frac{ρ_0}{d_j} - 1\right)_+ f_j \, t_j, \qquad
      t_j = \frac{P_j b}{\max(|P_j b|, |b|/5)}, \quad P_j = I - n_j n_j^T, \quad
      f_j = \min(1, \max(0, -\hat{g} \cdot n_j)),

  with ĝ the unit direction from the end-effector to G, and R + C replaces R. The
  links run from the base to the end-effector, so an end-effector that passes an obstacle on its
  far side from the base wraps the arm round it, where passing on the near side keeps the arm
  and the end-effector on one side (a choice of homotopy class that no point's repulsion makes).
  A circulating field is the remedy of Singh, Stephanou and Wen (1996) for the local minima of
  potential fields; the rule that picks the side is ours.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Callable, Sequence

import torch

from vanet.errors import ParameterError
from vanet.planning.obstacles import Circle, _closest_on_segment, clearance, link_distances
from vanet.planning.verdicts import Verdict


@dataclasses.dataclass(frozen=True)
class FieldConfig:
    """The potential field every :class:`PotentialFieldPlanner` of a run uses.

    Attributes:
        influence: ρ0 [m]: obstacles farther than this are not felt.
        gain: k, the repulsion gain (dimensionless); 0 switches the obstacle terms off.
        step: L [m]: the farthest a virtual end-point's desired point lies from it.
        floor: Distance floor [m] of the repulsion (d_j is clamped to it, so R stays finite).
        circulation: c, the end-effector's tangential term's strength relative to the repulsion
            (dimensionless; ours, not in the paper; module docstring); 0 (the default) switches
            it off.
    """

    influence: float = 0.15
    gain: float = 3.0
    step: float = 0.05
    floor: float = 1e-6
    circulation: float = 0.0

    def __post_init__(self) -> None:
        self.check()

    def check(self) -> None:
        """Positive influence, step and floor; a non-negative gain; all finite."""
        for name in ("influence", "step", "floor"):
            if not (math.isfinite(getattr(self, name)) and getattr(self, name) > 0):
                raise ParameterError(f"{name}: must be > 0, got {getattr(self, name)}")
        for name in ("gain", "circulation"):
            if not (math.isfinite(getattr(self, name)) and getattr(self, name) >= 0):
                raise ParameterError(f"{name}: must be >= 0, got {getattr(self, name)}")


#: The field of :class:`FieldConfig`'s defaults.
DEFAULT_FIELD = FieldConfig()


def _circle_arrays(circles: Sequence) -> tuple[torch.Tensor, torch.Tensor] | None:
    """Centres (B or 1, O, l) and radii (B or 1, O) of circles (or balls), stacked for sensing."""
    if not circles:
        return None
    centers = [torch.as_tensor(c.center, dtype=torch.float64) for c in circles]
    centers = [c.reshape(-1, c.shape[-1]) for c in centers]
    radii = [torch.as_tensor(c.radius, dtype=torch.float64).reshape(-1) for c in circles]
    return torch.stack(torch.broadcast_tensors(*centers), 1), torch.stack(
        torch.broadcast_tensors(*radii), 1
    )


class Sensor:
    """What one subsystem senses of its obstacles: signed distances and outward unit normals.

    Circles (:class:`~vanet.planning.obstacles.Circle`, :class:`CircleBatch`) are sensed in closed form, all
    at once: d = |X - c| - r, n = (X - c)/|X - c|. Other obstacles (capsules, boxes) by autograd of
    their exact signed distance: n = ∂d/∂X.

    Args:
        obstacles: The obstacles (O of them), objects with ``point_distance``.
    """

    def __init__(self, obstacles: Sequence = ()):
        self.obstacles = tuple(obstacles)
        is_circle = [isinstance(o, (Circle, CircleBatch)) for o in self.obstacles]
        self._circles = _circle_arrays([o for o, c in zip(self.obstacles, is_circle) if c])
        self._others = tuple(o for o, c in zip(self.obstacles, is_circle) if not c)

    def __call__(self, x: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        """Sense from point ``x`` (B, l) [m]: (B, O) distances d_j [m], (B, O, l) normals n_j.

        Circles come first, then the other obstacles, each group in the given order.
        """
        b, l = x.shape
        d, n = [x.new_zeros(b, 0)], [x.new_zeros(b, 0, l)]
        if self._circles is not None:
            center, radius = (t.to(x) for t in self._circles)
            rel = x[:, None, :] - center  # (B, O_c, l)
            dist = rel.norm(dim=-1)
            d.append(dist - radius)
            n.append(rel / dist.clamp_min(torch.finfo(x.dtype).tiny)[..., None])
        if self._others:
            with torch.inference_mode(False), torch.enable_grad():  # also from inference mode
                xr = x.detach()[:, None, :].expand(b, len(self._others), l).clone()
                xr.requires_grad_(True)
                dj = torch.stack(
                    [o.point_distance(xr[:, j]) for j, o in enumerate(self._others)], -1
                )
                (nj,) = torch.autograd.grad(dj.sum(), xr)
            d.append(dj.detach())
            n.append(nj)
        return torch.cat(d, 1), torch.cat(n, 1)


def _strength(d: torch.Tensor, field: FieldConfig) -> torch.Tensor:
    """(ρ0/d_j - 1)_+ (B, O) of sensed distances ``d`` [m], d clamped at the field's floor."""
    return (field.influence / d.clamp_min(field.floor) - 1.0).clamp_min(0.0)


def push(d: torch.Tensor, n: torch.Tensor, field: FieldConfig) -> torch.Tensor:
    """R = k Σ_j (ρ0/d_j - 1)_+ n_j (B, l) from sensed distances (B, O) and normals (B, O, l)."""
    return field.gain * (_strength(d, field)[..., None] * n).sum(1)


def repulsion(x: torch.Tensor, sensor: Sensor, field: FieldConfig) -> torch.Tensor:
    """R(X) = k Σ_j (ρ0/d_j - 1)_+ n_j, (B, l) -> (B, l), dimensionless."""
    return push(*sensor(x), field)


def circulation(
    x: torch.Tensor, heading: torch.Tensor, d: torch.Tensor, n: torch.Tensor, field: FieldConfig
) -> torch.Tensor:
    """C(X) = c k Σ_j (ρ0/d_j - 1)_+ f_j t_j (module docstring), dimensionless.

    Args:
        x: (B, l) the end-effector's position [m], the arm's base at the origin.
        heading: (B, l) the unit direction ĝ to its target.
        d, n: (B, O) distances [m] and (B, O, l) outward normals it senses at ``x``.
        field: c, k, ρ0 and the distance floor.

    Returns:
        (B, l): toward the base side of the obstacles in the way, zero beyond ρ0 and for an
        obstacle behind (ĝ · n_j >= 0).
    """
    b = -x[:, None, :]  # (B, 1, l) toward the base
    side = b - (b * n).sum(-1, keepdim=True) * n  # P_j b, (B, O, l)
    floor = (0.2 * b.norm(dim=-1, keepdim=True)).clamp_min(torch.finfo(x.dtype).tiny)
    t = side / side.norm(dim=-1, keepdim=True).clamp_min(floor)
    ahead = (-(heading[:, None, :] * n).sum(-1)).clamp(0.0, 1.0)
    size = _strength(d, field) * ahead
    return field.circulation * field.gain * (size[..., None] * t).sum(1)


@dataclasses.dataclass(frozen=True)
class CircleBatch:
    """One circle per batch element (a batch of scenes): ``center`` (B, 2) [m], ``radius`` (B,) [m].

    Points and segments passed in have the batch dimension first: (B, ..., 2). In 3-D (``center``
    (B, 3), points (B, ..., 3)) it is one ball (sphere) per batch element.
    """

    center: torch.Tensor
    radius: torch.Tensor

    def _align(self, x: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        shape = (x.shape[0],) + (1,) * (x.dim() - 2)
        c = self.center.to(x).reshape(*shape, x.shape[-1])
        return c, self.radius.to(x).reshape(shape)

    def point_distance(self, x: torch.Tensor) -> torch.Tensor:
        """Signed distance of points ``x`` (B, ..., 2) -> (B, ...) [m]."""
        c, r = self._align(x)
        return (x - c).norm(dim=-1) - r

    def segment_distance(self, a: torch.Tensor, b: torch.Tensor) -> torch.Tensor:
        """Signed distance of segments a-b (B, ..., 2) -> (B, ...) [m]: exact along the segment."""
        c, r = self._align(a)
        c = c.expand_as(a)
        return (c - _closest_on_segment(c, a, b)).norm(dim=-1) - r


class Outcome(Verdict):
    """How a motion among obstacles ended, judged by the end-effector's goal and the clearance."""

    REACHED = (
        "reached",
        "the end-effector is within the tolerance of its goal and no link ever touched an obstacle",
    )
    COLLISION = ("collision", "a link entered an obstacle (clearance <= 0) at some step")
    GOAL_IN_OBSTACLE = (
        "goal_in_obstacle",
        "the goal lies inside an obstacle: no collision-free posture reaches it",
    )
    UNREACHABLE = (
        "unreachable",
        "even without obstacles the working joints cannot bring the end-effector to the goal",
    )
    TRAPPED = (
        "trapped",
        "reachable without obstacles, but the motion stopped short: a local minimum of the field",
    )
    MAX_STEPS = (
        "max_steps",
        "clear of the obstacles and short of the goal when the solver's step limit stopped the "
        "motion: still moving, not shown to be a trap",
    )


@dataclasses.dataclass(frozen=True)
class Assessment:
    """The verdict on a batch of motions among obstacles.

    Attributes:
        clearance: (B, T) smallest signed link-obstacle distance at every row [m] (exact along the
            links, :func:`vanet.planning.obstacles.clearance`).
        min_clearance: (B,) its minimum over each element's rows [m].
        goal_error: (B,) final distance of the end-effector from its goal [m].
        outcome: One :class:`Outcome` per element.
        message: One line per element saying why, with the numbers.
        link_clearance: (B, T, m) each link's smallest signed distance to the obstacles [m].
        between: (B, T - 1) certified lower bounds of the clearance along the joint-space chord
            between consecutive rows (:func:`chord_clearance`), or None if not computed.
    """

    clearance: torch.Tensor
    min_clearance: torch.Tensor
    goal_error: torch.Tensor
    outcome: tuple[Outcome, ...]
    message: tuple[str, ...]
    link_clearance: torch.Tensor | None = None
    between: torch.Tensor | None = None


def assess(
    joints: torch.Tensor,
    s: torch.Tensor,
    obstacles: Sequence,
    goal: torch.Tensor | Sequence[float],
    reference_error: torch.Tensor | None = None,
    tol: float = 1e-3,
    radii: float | torch.Tensor = 0.0,
    between: torch.Tensor | None = None,
    angle: torch.Tensor | None = None,
    angle_tol: float = math.radians(1.0),
    status: Sequence | None = None,
) -> Assessment:
    """Judge motions among obstacles: clearance at every row, and how each one ended.

    Args:
        joints: (B, T, m + 1, p) base (or joint 1), joint and end-effector positions along the
            motions [m], p = 2 in the plane, 3 in space.
        s: (B, T) time variable of the rows.
        obstacles: The obstacles (``segment_distance`` and ``point_distance``).
        goal: (p,) or (B, p) goal position of the end-effector [m].
        reference_error: (B,) final goal error [m] of the same motion without obstacles (the
            end-effector's ``goal`` planner alone, same fixed joints), or None if not run: it tells
            an unreachable goal from a trap.
        tol: The end-effector reached its goal when within ``tol`` [m].
        radii: The links' radii [m] (:func:`vanet.planning.obstacles.link_distances`).
        between: (B, T - 1) certified lower bounds of the clearance between consecutive rows
            (:func:`chord_clearance`), or None: rows only.
        angle: (B,) final angle [rad] between the end-effector's frame and its goal orientation
            (pose goals), or None: position goals.
        angle_tol: With ``angle``, reached also needs the angle within this [rad].
        status: The solver's :class:`~vanet.generation.Status` of each motion, or None: a motion
            short of its goal that the step limit stopped (``max_steps``) is then
            :attr:`Outcome.MAX_STEPS`, not a trap (it had not come to rest).

    Returns:
        The :class:`Assessment`.
    """
    b = joints.shape[0]
    goal = torch.as_tensor(goal, dtype=joints.dtype).expand(b, joints.shape[-1])
    dist = link_distances(joints, obstacles, radii)  # (B, T, m, O)
    clear = clearance(joints, obstacles, radii)  # (B, T)
    low = clear.amin(-1)
    gap = None if between is None or between.shape[-1] == 0 else between.amin(-1)
    err = (joints[:, -1, -1] - goal).norm(dim=-1)
    turned = torch.zeros_like(err) if angle is None else angle.to(err)
    inside = torch.stack([o.point_distance(goal) for o in obstacles], -1) if obstacles else None
    outcome, message = [], []
    for i in range(b):
        if inside is not None and bool((inside[i] <= 0).any()):
            j = int(inside[i].argmin())
            outcome.append(Outcome.GOAL_IN_OBSTACLE)
            message.append(
                f"goal {_xy(goal[i])} lies {-float(inside[i, j]):.3g} m inside obstacle {j + 1}: "
                "no collision-free posture reaches it"
            )
        elif float(low[i]) <= 0:
            t = int((clear[i] <= 0).nonzero()[0])
            link, ob = divmod(int(dist[i, t].argmin()), dist.shape[-1])
            outcome.append(Outcome.COLLISION)
            message.append(
                f"link {link + 1} entered obstacle {ob + 1} at s = {float(s[i, t]):.4g} "
                f"(clearance {float(low[i]):.3g} m)"
            )
        elif gap is not None and between is not None and float(gap[i]) <= 0:
            t = int((between[i] <= 0).nonzero()[0])
            outcome.append(Outcome.COLLISION)
            message.append(
                f"a link enters an obstacle between s = {float(s[i, t]):.4g} and "
                f"{float(s[i, t + 1]):.4g} (clearance bound {float(gap[i]):.3g} m along the chord)"
            )
        elif float(err[i]) <= tol and float(turned[i]) <= angle_tol:
            outcome.append(Outcome.REACHED)
            turn = "" if angle is None else f" and {math.degrees(float(turned[i])):.3g}°"
            floor = float(low[i]) if gap is None else min(float(low[i]), float(gap[i]))
            message.append(
                f"end-effector {1000 * float(err[i]):.3g} mm{turn} from the goal, "
                f"clearance >= {floor:.3g} m"
            )
        elif reference_error is not None and float(reference_error[i]) > tol:
            outcome.append(Outcome.UNREACHABLE)
            message.append(
                f"goal {_xy(goal[i])} is out of reach of the working joints: without obstacles "
                f"the end-effector stops {float(reference_error[i]):.3g} m from it"
            )
        elif status is not None and getattr(status[i], "value", status[i]) == "max_steps":
            outcome.append(Outcome.MAX_STEPS)
            turn = "" if angle is None else f" and {math.degrees(float(turned[i])):.3g}°"
            message.append(
                f"stopped by the step limit {float(err[i]):.3g} m{turn} from the goal, still "
                "moving (not shown to be a trap)"
            )
        else:
            outcome.append(Outcome.TRAPPED)
            known = "" if reference_error is None else " although it is reachable without obstacles"
            turn = "" if angle is None else f" and {math.degrees(float(turned[i])):.3g}°"
            message.append(
                f"trapped {float(err[i]):.3g} m{turn} from the goal{known} (a local minimum of "
                "the field)"
            )
    links = dist.amin(-1) if dist.shape[-1] else dist.new_full(dist.shape[:-1], math.inf)
    return Assessment(clear, low, err, tuple(outcome), tuple(message), links, between)


def _xy(x: torch.Tensor) -> str:
    return "(" + ", ".join(f"{float(v):.3g}" for v in x) + ")"


def chord_clearance(
    theta: torch.Tensor,
    joints_of: Callable[[torch.Tensor], torch.Tensor],
    reach: torch.Tensor,
    obstacles: Sequence,
    radii: float | torch.Tensor = 0.0,
    depth: int = 12,
) -> torch.Tensor:
    r"""Certified lower bounds of the clearance along the joint-space chords between rows.

    Between rows a and b the arm is taken along the chord θ(t) = θ_a + t (θ_b − θ_a), t ∈ [0, 1].
    Turning joint j moves every point beyond it at most ρ_j |dθ_j| (ρ_j bounds its distance
    from the joint: ``reach``), so along the chord no point of the arm moves farther than
    D = Σ_j ρ_j |θ_b,j − θ_a,j|, and the clearance c (1-Lipschitz in the links' displacement)
    is at least max(c_a − t D, c_b − (1 − t) D):

    .. math::
        c(t) \ge \begin{cases} (c_a + c_b - D)/2 & |c_a - c_b| \le D \\
        \min(c_a, c_b) & \text{otherwise.} \end{cases}

    A chord whose bound is not positive while both ends are clear is halved (the clearance of
    the midpoint computed exactly) up to ``depth`` times; the answer is the smallest bound of
    the pieces, so a positive value proves that no posture of the chord touches an obstacle.

    Args:
        theta: (B, T, m) joint angles of the rows [rad].
        joints_of: Joint positions of postures, (N, m) -> (N, m + 1, p) [m].
        reach: (m,) ρ_j [m]: no point of the links beyond joint j is farther from joint j.
        obstacles: The obstacles.
        radii: The links' radii [m].
        depth: Halvings at most per chord (2^depth pieces).

    Returns:
        (B, T - 1) lower bounds [m] (+inf without obstacles).
    """
    b, t, m = theta.shape
    if not obstacles or t < 2:
        return theta.new_full((b, max(t - 1, 0)), math.inf)
    rho = torch.as_tensor(reach, dtype=theta.dtype, device=theta.device)

    def clear(th: torch.Tensor) -> torch.Tensor:
        return clearance(joints_of(th), obstacles, radii)

    rows = clear(theta.reshape(b * t, m)).reshape(b, t)
    lo_th, hi_th = theta[:, :-1].reshape(-1, m), theta[:, 1:].reshape(-1, m)
    lo_c, hi_c = rows[:, :-1].reshape(-1), rows[:, 1:].reshape(-1)
    owner = torch.arange(lo_c.numel(), device=theta.device)
    out = torch.full_like(lo_c, math.inf)
    for level in range(depth + 1):
        span = ((hi_th - lo_th).abs() * rho).sum(-1)  # D
        bound = torch.where(
            (lo_c - hi_c).abs() <= span, 0.5 * (lo_c + hi_c - span), torch.minimum(lo_c, hi_c)
        )
        split = (bound <= 0) & (lo_c > 0) & (hi_c > 0) & (level < depth)
        done = ~split
        out.scatter_reduce_(0, owner[done], bound[done], "amin")
        if not split.any():
            break
        a, z, ca, cz, who = lo_th[split], hi_th[split], lo_c[split], hi_c[split], owner[split]
        mid = 0.5 * (a + z)
        cm = clear(mid)
        lo_th, hi_th = torch.cat((a, mid)), torch.cat((mid, z))
        lo_c, hi_c = torch.cat((ca, cm)), torch.cat((cm, cz))
        owner = torch.cat((who, who))
    return out.reshape(b, t - 1)
