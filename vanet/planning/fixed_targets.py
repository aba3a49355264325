"""The fixed-target planners of Figs. 8 and 9: a goal, the initial position, the manipulator base.

A ``goal`` subsystem is sent to its desired point G with the inverse-distance schedule of Fig. 8
(W = w / |G - X|, the default: the point reaches G exactly); ``hold`` keeps a point where it
started (Fig. 8(c)) and ``base`` pulls it toward the base (Fig. 8(d)), both with W = diag(w):
they state preferences, not goals, and need not be reached for a motion to converge.
"""

from __future__ import annotations

import torch

from vanet.planning.base_planner import Planner, check_values


class GoalPlanner(Planner):
    """A fixed desired point G (Figs. 8 and 9).

    Args:
        goal: (l,) or (B, l) desired point [m].
        weight: w of W = diag(w) (scalar or per coordinate).
        schedule: ``inverse-distance`` (W = w / |G - X|, Fig. 8: the default) or ``constant``.
        min_distance: Floor [m] of the inverse-distance schedule.
        required: Whether the point must reach G for convergence (default yes).
        pose: Pose coordinates (:class:`~vanet.planning.base_planner.Planner`); on them a pose
            goal is a :class:`~vanet.planning.pose_planner.PosePlanner`.

    Raises:
        ParameterError: An argument out of its range (the error names it).
    """

    def __init__(
        self,
        goal,
        weight: float | tuple[float, ...] = 1.0,
        schedule: str = "inverse-distance",
        min_distance: float = 1e-5,
        required: bool | None = None,
        pose: bool = False,
    ):
        super().__init__(weight, schedule, min_distance, required, pose)
        check_values("goal", goal)
        self.goal = goal

    def target(self, x: torch.Tensor, s: torch.Tensor) -> torch.Tensor:
        """G, broadcast to (B, l)."""
        return torch.as_tensor(self.goal, dtype=x.dtype, device=x.device).expand_as(x)


class HoldPlanner(Planner):
    """Keep the initial position: X^{k*} = X^k(0) (Fig. 8(c)); a preference, not required.

    Arguments as :class:`~vanet.planning.base_planner.Planner` (W = diag(w) by default).
    """

    required = False

    def target(self, x: torch.Tensor, s: torch.Tensor) -> torch.Tensor:
        """X^k(0), (B, l)."""
        if self.x0 is None:
            raise RuntimeError("HoldPlanner.target called before reset(x0)")
        return self.x0


class BasePlanner(Planner):
    """Pull toward the manipulator base, the origin of the task coordinates (Fig. 8(d)).

    A preference, not required. Arguments as :class:`~vanet.planning.base_planner.Planner`
    (W = diag(w) by default).
    """

    required = False

    def target(self, x: torch.Tensor, s: torch.Tensor) -> torch.Tensor:
        """The origin, (B, l)."""
        return torch.zeros_like(x)


__all__ = ["BasePlanner", "GoalPlanner", "HoldPlanner"]
