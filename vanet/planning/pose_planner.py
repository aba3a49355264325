"""The pose planner: a fixed position and/or orientation goal on pose coordinates (l = 6).

The error of a pose subsystem is measured by the generator's pose group
(:func:`vanet.generation.pose.pose_error`), never as φ* − φ; see ``docs/spatial.md``.
"""

from __future__ import annotations

from collections.abc import Sequence

import torch

from vanet.planning.base_planner import POSE_DIM, Planner, check_values, refuse


class PosePlanner(Planner):
    """A fixed pose goal on pose coordinates X = (p, φ = log R): target X* = (p*, φ*).

    The generator's pose groups measure the error as e = (p* − p, log(Rᵀ R*)) (never φ* − φ,
    :func:`vanet.generation.pose.pose_error`); the inverse-distance schedule of Fig. 8 divides each part of
    W by its own distance (:func:`scale`), so that each is an exact penalty.

    Args:
        goal: (6,) or (B, 6) target (p* [m], φ* [rad]); an uncontrolled part's entries are
            ignored (the target keeps the current value there).
        weight: (w_p, w_R) [N/m, N·m/rad], or 6 values (w_x, w_y, w_z, w_rx, w_ry, w_rz), per axis
            of the point's frame for the orientation.
        schedule: ``inverse-distance`` or ``constant``.
        min_distance: Floor [m, rad] of the inverse-distance schedule.
        required: Whether the point must reach its target for convergence (default yes).
        pose: Must be True (the planner exists on pose coordinates only).
        controls: Which parts (position, orientation) the goal gives; the other's weights are 0.

    Raises:
        ParameterError: An argument out of its range (the error names it).
    """

    def __init__(
        self,
        goal,
        weight: Sequence[float] = (1.0, 1.0),
        schedule: str = "inverse-distance",
        min_distance: float = 1e-5,
        required: bool | None = None,
        pose: bool = True,
        controls: tuple[bool, bool] = (True, True),
    ):
        check_values("weight", weight, (1,))
        w = tuple(float(v) for v in weight)
        if len(w) == 2:
            w = (w[0],) * 3 + (w[1],) * 3
        if len(w) != POSE_DIM:
            refuse("weight", f"expected 2 or 6 values >= 0, not all zero, got {weight!r}")
        if pose is not True:
            refuse("pose", "must be True: a PosePlanner plans pose coordinates")
        super().__init__(w, schedule, min_distance, required, pose=True)
        check_values("goal", goal)
        if torch.as_tensor(goal).shape[-1] != POSE_DIM:
            refuse(
                "goal",
                f"expected (p* [m], φ* [rad]): 6 values, got {tuple(torch.as_tensor(goal).shape)}",
            )
        if len(controls) != 2 or not any(controls):
            refuse(
                "controls",
                f"expected (position, orientation) with at least one True, got {controls!r}",
            )
        self.goal = goal
        self.controls = tuple(bool(c) for c in controls)

    def target(self, x: torch.Tensor, s: torch.Tensor) -> torch.Tensor:
        """X* (B, 6), the current value in an uncontrolled part."""
        goal = torch.as_tensor(self.goal, dtype=x.dtype, device=x.device).expand_as(x)
        if all(self.controls):
            return goal
        keep = torch.tensor(self.controls, device=x.device).repeat_interleave(3)
        return torch.where(keep, goal, x)


__all__ = ["PosePlanner"]
