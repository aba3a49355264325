"""The potential-field planner of Fig. 10: away from the obstacles a subsystem senses, toward its goal.

The field itself (sensing, repulsion, the run's outcome among obstacles) is
:mod:`vanet.planning.field`; this is the planner every subsystem of Fig. 10 runs on its own point.
"""

from __future__ import annotations

from collections.abc import Sequence

import torch

from vanet.planning.base_planner import Plan, Planner, check_values, refuse, scale
from vanet.planning.field import DEFAULT_FIELD, FieldConfig, Sensor, circulation, push


class PotentialFieldPlanner(Planner):
    r"""Desired point and weight of one subsystem from its own point, goal and sensed obstacles (Fig. 10).

    The paper says only that the desired position of each virtual end-point "is determined by a
    direction opposing to the obstacles, and the one for the actual end-effector is based on a
    composing vector of the direction opposing to the obstacles and the direction toward the goal
    ... like a kind of the artificial potential field approach". The planner is built from its own
    point X, its own goal G (if it has one) and the obstacles it senses, and it is called with its
    own point only: it knows nothing of the other subsystems. With R(X) the repulsion of
    :func:`vanet.planning.field.repulsion`, a virtual end-point (no goal) plans a step of at most L along
    R with a weight that grows with |R|, X* = X + L R / max(1, |R|), W = w max(1, |R|) / L; the
    actual end-effector (goal G, ρ = |G - X|) composes the goal direction with the repulsion,
    X* = G + ρ min(1, ρ/ρ0) R, W = w / ρ (the equations and their reasons: :mod:`vanet.planning.field`).
    Far from obstacles the end-effector's planner is exactly the ``goal`` planner with the
    inverse-distance schedule, and a virtual end-point has no target of its own (X* = X, E = 0).
    The field's ``circulation`` (ours, off by default) changes the end-effector's plan only: it
    turns round an obstacle in its way on the side facing the base.

    Args:
        obstacles: What the subsystem senses (objects with ``point_distance``:
            :mod:`vanet.planning.obstacles`).
        goal: (l,) or (B, l) goal G [m] of the actual end-effector; None for a virtual end-point.
        field: Influence distance, gain and step length.
        weight: w of W (scalar or per coordinate).
        schedule: For a goal: ``inverse-distance`` (W = w / |G - X|, Fig. 8) or ``constant``.
        min_distance: Floor [m] of the inverse-distance schedule.
        required: Whether the point must reach its target for convergence (default: only a point
            with a goal; a virtual end-point's step away from obstacles is a preference).
        pose: The point has pose coordinates (p, φ), l = 6: the obstacles are sensed by the
            position p, and the orientation is planned as :class:`PosePlanner` plans it.
        orientation: (3,) or (B, 3) target rotation vector φ* = log R* on pose coordinates, or
            None (orientation free: weight 0).

    Raises:
        ParameterError: An argument out of its range (the error names it).
    """

    def __init__(
        self,
        obstacles: Sequence = (),
        goal=None,
        field: FieldConfig = DEFAULT_FIELD,
        weight: float | tuple[float, ...] = 1.0,
        schedule: str = "inverse-distance",
        min_distance: float = 1e-5,
        required: bool | None = None,
        pose: bool = False,
        orientation=None,
    ):
        required = goal is not None if required is None else required
        super().__init__(weight, schedule, min_distance, required, pose)
        if not isinstance(field, FieldConfig):
            refuse("field", f"must be a FieldConfig, got {type(field).__name__}")
        for j, obstacle in enumerate(obstacles):
            if not callable(getattr(obstacle, "point_distance", None)):
                refuse("obstacles", f"[{j}] is not an obstacle (no point_distance): {obstacle!r}")
        if goal is not None:
            check_values("goal", goal)
        if orientation is not None:
            if not pose:
                refuse("orientation", "needs pose coordinates (pose=True)")
            check_values("orientation", orientation)
        self.sensor = Sensor(obstacles)
        self.goal = goal
        self.orientation = orientation
        self.field = field

    @property
    def avoids(self) -> bool:
        """A virtual end-point without a goal only keeps off the obstacles."""
        return self.goal is None

    def target(self, x: torch.Tensor, s: torch.Tensor) -> torch.Tensor:
        """X^{k*} (B, l) [m], as :meth:`plan`."""
        return self.plan(x, s).target

    def retarget(self, goals: torch.Tensor) -> None:
        """A goal per batch element (B, l); on pose coordinates (B, 6) sets position and orientation."""
        if not self.pose:
            self.goal = goals
            return
        self.goal = goals[..., :3]
        if self.orientation is not None:
            self.orientation = goals[..., 3:]

    def plan(self, x: torch.Tensor, s: torch.Tensor) -> Plan:
        """X^{k*} and the diagonal of W^k (B, l) for the current point ``x`` (B, l).

        On pose coordinates the position (B, 3) is planned among the obstacles as above and the
        orientation as a ``pose`` planner's (its target R*, or the current φ with zero weight).
        """
        w = torch.as_tensor(self.weight, dtype=x.dtype, device=x.device).expand_as(x)
        if not self.pose:
            return self._position(x, w)
        place = self._position(x[:, :3], w[:, :3])
        if self.orientation is None:
            turn = x[:, 3:]
        else:
            turn = torch.as_tensor(self.orientation, dtype=x.dtype, device=x.device)
            turn = turn.expand_as(x[:, 3:])
        wr = w[:, 3:]
        if self.schedule == "inverse-distance":
            angle = scale(torch.cat((x[:, :3], turn), -1), x, pose=True)[:, 3:]
            wr = wr / angle.clamp_min(self.min_distance)
        return Plan(torch.cat((place.target, turn), -1), torch.cat((place.weight, wr), -1))

    def _position(self, x: torch.Tensor, w: torch.Tensor) -> Plan:
        """The plan of Fig. 10 for positions ``x`` (B, p) with weights ``w`` (B, p)."""
        d, n = self.sensor(x)  # sensed once, for the repulsion and the circulation
        r = push(d, n, self.field)  # R(X), (B, p)
        if self.goal is None:
            size = r.norm(dim=-1, keepdim=True).clamp_min(1.0)
            return Plan(x + self.field.step * r / size, w * size / self.field.step)
        goal = torch.as_tensor(self.goal, dtype=x.dtype, device=x.device).expand_as(x)
        rho = (goal - x).norm(dim=-1, keepdim=True)
        fade = (rho / self.field.influence).clamp_max(1.0)
        if self.field.circulation:
            heading = (goal - x) / rho.clamp_min(torch.finfo(x.dtype).tiny)
            r = r + circulation(x, heading, d, n, self.field)
        if self.schedule == "inverse-distance":
            w = w / rho.clamp_min(self.min_distance)
        return Plan(goal + rho * fade * r, w)


__all__ = ["PotentialFieldPlanner"]
