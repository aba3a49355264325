"""The eager loop's working set: W of a batch's B elements, stepped together, and their plans.

:class:`Batch` is the set's state, :class:`Planning` each holder's plan for it (planners keep
per-element state for the whole batch), :class:`Run` a run in progress (the set, its plans and
record, and the whole batch's results). :class:`~vanet.generation.Generator` drives them.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Sequence

import torch

from vanet.generation.subsystems import Kinematics, SubsystemGroup
from vanet.generation.trajectory import Recorder


@dataclasses.dataclass
class Batch:
    """The working set: W of the B elements, stepped together.

    Attributes:
        ids: (W,) their indices in the batch.
        y: (W, m + n_local) state (u, Λ).
        kins: Each holder's kinematics at θ = ḡ(u).
        s: (W,) time variable.
        h: (W,) next step size (0 before the first step).
        steps: (W,) accepted steps.
        code: (W,) status code (:data:`RUNNING` while the element runs).
        arrival: (W,) first s at which every required point was within the goal tolerance (nan:
            not yet).
        fresh: (W,) the state is new (not yet recorded).
        theta0: (W, m) θ(0).
        free: (W, m) 1 for the joints that move, 0 for the fixed ones (26).
        fail: (W, m) s at which each joint fails (inf: never).
        started: Every element has a step size (after the first iteration).
    """

    ids: torch.Tensor
    y: torch.Tensor
    kins: list[Kinematics]
    s: torch.Tensor
    h: torch.Tensor
    steps: torch.Tensor
    code: torch.Tensor
    arrival: torch.Tensor
    fresh: torch.Tensor
    theta0: torch.Tensor
    free: torch.Tensor
    fail: torch.Tensor
    started: bool = False

    def select(self, keep: torch.Tensor) -> Batch:
        """The elements at positions ``keep`` (K,) of the set."""
        fields: dict = {"started": self.started}
        for f in dataclasses.fields(self):
            if f.name == "started":
                continue
            v = getattr(self, f.name)
            fields[f.name] = (
                [Kinematics(*(t.index_select(0, keep) for t in k)) for k in v]
                if f.name == "kins"
                else v.index_select(0, keep)
            )
        return Batch(**fields)


@dataclasses.dataclass
class Run:
    """An eager run in progress.

    The working set, its plans and record, and the whole batch's accepted steps, status codes
    and arrivals (written where elements leave the set).
    """

    batch: Batch
    planning: Planning
    optional: torch.Tensor
    record: Recorder
    codes: torch.Tensor
    steps: torch.Tensor
    arrival: torch.Tensor

    def keep(self) -> None:
        """Write the working set's codes, steps and arrivals into the whole batch's."""
        ids = self.batch.ids
        self.codes[ids], self.steps[ids] = self.batch.code, self.batch.steps
        self.arrival[ids] = self.batch.arrival


class Planning:
    """Each holder's plan for the working set.

    Planners keep per-element state for the whole batch (X(0), goals), so once the set is
    compacted they are asked for the whole batch: the set's points are written into the whole
    batch's (the others keep their last) and the set's plans read back.
    """

    def __init__(self, groups: Sequence[SubsystemGroup], batch: Batch):
        self.groups = groups
        self.compacted = False
        self.points = [k.points.clone() for k in batch.kins]
        self.s = batch.s.clone()

    def plans(self, batch: Batch) -> list[tuple[torch.Tensor, torch.Tensor]]:
        """(targets, weights) (W, n_h, l) of each holder."""
        if not self.compacted:
            return [g.plan(k.points, batch.s) for g, k in zip(self.groups, batch.kins)]
        self.s.index_copy_(0, batch.ids, batch.s)
        plans = []
        for g, k, whole in zip(self.groups, batch.kins, self.points):
            whole.index_copy_(0, batch.ids, k.points)
            targets, weights = g.plan(whole, self.s)
            plans.append((targets.index_select(0, batch.ids), weights.index_select(0, batch.ids)))
        return plans
