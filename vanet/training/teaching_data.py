"""Teaching data of the training mode (Sec. III-A.1, III-C.1): postures and virtual end-points.

The paper trains on a posture grid, "five different angles for each joint θ_i = 0, 0.5, 1.0, 1.5,
2.0 (rad)", i.e. all 5^5 = 3125 postures of the five-joint arm, with the virtual end-points of
every subsystem computed by the exact kinematics (20)/(21) as teaching signals. Random postures
uniform within the joint limits (or a given range) are the second option; a held-out validation
set is drawn uniformly over the same domain.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Sequence
from typing import Literal, NamedTuple

import torch

from vanet.arms.virtual import KinematicModel, VirtualPoint
from vanet.errors import ParameterError
from vanet.limits import MAX_COUNT


class TeachingSet(NamedTuple):
    """Postures and the teaching signals of every subsystem at them.

    Attributes:
        theta: (N, m) joint vectors [rad], the networks' inputs.
        targets: (N, n, l) virtual end-points X_v^i = f^i(θ) (1), the teaching signals [m].
    """

    theta: torch.Tensor
    targets: torch.Tensor


@dataclasses.dataclass(frozen=True)
class DataConfig:
    """Where the teaching postures come from.

    Attributes:
        sampling: ``grid``: every combination of the ``grid`` values for every joint (the paper's
            5^5 = 3125 postures); ``random``: ``samples`` postures uniform in ``range``.
        grid: Joint values of the grid [rad], the same for every joint.
        samples: Number of random postures.
        range: (low, high) [rad] of every joint for random postures; default: the joint limits.
        validation: Number of held-out postures, uniform over the training domain (the grid's
            span, or the random range); 0 for none.
        seed: Seed of the random postures and of the validation set.
    """

    sampling: Literal["grid", "random"] = "grid"
    grid: tuple[float, ...] = (0.0, 0.5, 1.0, 1.5, 2.0)
    samples: int = 3125
    range: tuple[float, float] | None = None
    validation: int = 0
    seed: int = 0

    def __post_init__(self) -> None:
        self.check()

    def check(self) -> None:
        """Refuse an empty grid, repeated grid values, empty ranges and negative counts."""
        if self.sampling not in ("grid", "random"):
            raise ParameterError(f"sampling: must be grid or random, got {self.sampling!r}")
        if not self.grid:
            raise ParameterError("grid: needs at least one value")
        if not all(math.isfinite(v) for v in self.grid):
            raise ParameterError(f"grid: values must be finite, got {list(self.grid)}")
        if len(set(self.grid)) != len(self.grid):
            raise ParameterError(f"grid: values must be distinct, got {list(self.grid)}")
        if not 1 <= self.samples <= MAX_COUNT:
            raise ParameterError(f"samples: must be in [1, {MAX_COUNT:.0e}], got {self.samples}")
        if self.range is not None and not (
            len(self.range) == 2
            and all(math.isfinite(v) for v in self.range)
            and self.range[0] < self.range[1]
        ):
            raise ParameterError(f"range: low must be < high, got {list(self.range)}")
        if not 0 <= self.validation <= MAX_COUNT:
            raise ParameterError(
                f"validation: must be in [0, {MAX_COUNT:.0e}], got {self.validation}"
            )

    def domain(self, limits: torch.Tensor) -> torch.Tensor:
        """The box the postures lie in, (m, 2) [rad], given the joint limits (m, 2)."""
        if self.sampling == "grid":
            lo, hi = min(self.grid), max(self.grid)
        elif self.range is not None:
            lo, hi = self.range
        else:
            return limits.clone()
        return torch.tensor([[lo, hi]], dtype=limits.dtype).expand(limits.shape[0], 2).clone()


def posture_grid(values: Sequence[float], n_joints: int, dtype=torch.float64) -> torch.Tensor:
    """Every combination of ``values`` for ``n_joints`` joints: ``(len(values)^m, m)`` [rad].

    Rows are in lexicographic order, the last joint varying fastest (as ``itertools.product``).
    """
    axis = torch.tensor(list(values), dtype=dtype)
    mesh = torch.meshgrid(*([axis] * n_joints), indexing="ij")
    return torch.stack(mesh, dim=-1).reshape(-1, n_joints)


def random_postures(
    domain: torch.Tensor, count: int, generator: torch.Generator, dtype=torch.float64
) -> torch.Tensor:
    """``count`` postures uniform in the box ``domain`` (m, 2): ``(count, m)`` [rad]."""
    lo, hi = domain[:, 0].to(dtype), domain[:, 1].to(dtype)
    u = torch.rand(count, domain.shape[0], generator=generator, dtype=dtype)
    return lo + (hi - lo) * u


def teaching_set(
    arm: KinematicModel, points: Sequence[VirtualPoint], theta: torch.Tensor
) -> TeachingSet:
    """The teaching signals of ``points`` at postures ``theta`` (N, m), by the exact kinematics."""
    return TeachingSet(theta, arm.points(theta, tuple(points)))


def make_data(
    cfg: DataConfig, arm, points: Sequence[VirtualPoint], dtype=torch.float64
) -> tuple[TeachingSet, TeachingSet | None]:
    """The training set and the held-out validation set (None without ``cfg.validation``).

    Args:
        cfg: The data section.
        arm: The actual arm (its kinematics give the teaching signals, its limits the domain).
        points: The virtual end-points of the subsystems.
        dtype: Dtype of the postures and targets.
    """
    generator = torch.Generator().manual_seed(cfg.seed)
    domain = cfg.domain(arm.limits())
    if cfg.sampling == "grid":
        theta = posture_grid(cfg.grid, arm.n_joints, dtype)
    else:
        theta = random_postures(domain, cfg.samples, generator, dtype)
    train = teaching_set(arm, points, theta)
    if cfg.validation == 0:
        return train, None
    held_out = random_postures(domain, cfg.validation, generator, dtype)
    return train, teaching_set(arm, points, held_out)


__all__ = [
    "DataConfig",
    "TeachingSet",
    "make_data",
    "posture_grid",
    "random_postures",
    "teaching_set",
]
