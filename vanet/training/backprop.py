r"""Training mode (Sec. III-A.1, III-C.1): each subsystem's network learns its virtual arm's kinematics.

Every subsystem network is trained by error back-propagation on

.. math::

    E_v^i = \tfrac12 (X_v^i - o^i)^T (X_v^i - o^i) \quad (3), \qquad E_v = \sum_i E_v^i,

summed over the teaching postures (the vertical axis of Fig. 6). One *iteration* is one pass over
all teaching postures, in mini-batches of ``batch_size`` patterns presented in a fresh random
order; each mini-batch updates the weights by steepest descent on the *sum* of E_v over its
patterns, so the learning rate is per pattern, as in per-pattern (on-line) back-propagation, and
the generalised delta rule's momentum term carries over from one update to the next. With
mini-batches much smaller than the set, an iteration follows per-pattern updates closely; a single
batch of all postures does not (docs/training.md: why this reading, and what the printed settings
give under the others).

This module is the learning itself: its options (:class:`TrainOptions`), :func:`iterate` (one
iteration), the optimiser, and the :class:`Recorder` of the history (with TensorBoard scalars). A
training run -- data, network, the iterations, checkpoints, resuming -- is
:class:`vanet.training.trainer.Trainer` (``vanet.train``).
"""

from __future__ import annotations

import dataclasses
import math
from pathlib import Path
from typing import Literal, NamedTuple

import torch

from vanet.errors import ParameterError, VanetError
from vanet.networks import KinematicsNetwork, SinusoidalNetwork
from vanet.networks.cumulative import point_tag
from vanet.training.teaching_data import TeachingSet

#: The dtypes of :attr:`TrainOptions.dtype`.
DTYPES = {"float64": torch.float64, "float32": torch.float32}


@dataclasses.dataclass(frozen=True)
class TrainOptions:
    """How to train: the learning rule and its schedule, the presentation and the checkpoints.

    The defaults are the paper's settings as ``configs/train.yaml`` writes them (Sec. III-C.1:
    steepest descent, learning rate 1e-5 per pattern, with the generalised delta rule's
    momentum; ``docs/training.md`` says why these readings).

    Attributes:
        iterations: Passes over the teaching postures.
        lr: Learning rate per pattern (the update is lr times the gradient of E_v summed over a
            mini-batch) for ``sgd``; Adam's step size for ``adam``.
        momentum: Momentum term α of the generalised delta rule (``sgd`` only), in [0, 1).
        optimizer: ``sgd`` (steepest descent, the paper's back-propagation) or ``adam``.
        schedule: ``constant`` learning rate, or ``cosine`` decay to 0 over the iterations.
        batch_size: Patterns per update (1: per-pattern updates; all: one batch update).
        shuffle: Present the patterns in a fresh random order each iteration.
        seed: Seed of the initial weights and of the presentation order.
        dtype: Dtype of the weights and data, ``float64`` or ``float32``.
        checkpoint_every: Write a checkpoint every this many iterations (and at the end).

    Raises:
        ParameterError: A value out of its range (the error names the field).
    """

    iterations: int = 100
    lr: float = 1.0e-5
    momentum: float = 0.9
    optimizer: Literal["sgd", "adam"] = "sgd"
    schedule: Literal["constant", "cosine"] = "constant"
    batch_size: int = 125
    shuffle: bool = True
    seed: int = 0
    dtype: Literal["float64", "float32"] = "float64"
    checkpoint_every: int = 10

    def __post_init__(self) -> None:
        self.check()

    def check(self) -> None:
        """Counts >= 1, a positive finite rate, a momentum in [0, 1), known names."""
        for key in ("iterations", "batch_size", "checkpoint_every", "seed"):
            value = getattr(self, key)
            if isinstance(value, bool) or not isinstance(value, int):
                raise ParameterError(f"{key}: expected an integer, got {value!r}")
        for key in ("iterations", "batch_size", "checkpoint_every"):
            if getattr(self, key) < 1:
                raise ParameterError(f"{key}: must be >= 1, got {getattr(self, key)}")
        if not (math.isfinite(self.lr) and self.lr > 0):
            raise ParameterError(f"lr: must be > 0, got {self.lr}")
        if not 0 <= self.momentum < 1:
            raise ParameterError(f"momentum: must be in [0, 1), got {self.momentum}")
        for key, allowed in (
            ("optimizer", ("sgd", "adam")),
            ("schedule", ("constant", "cosine")),
            ("dtype", tuple(DTYPES)),
        ):
            if getattr(self, key) not in allowed:
                raise ParameterError(
                    f"{key}: must be {' or '.join(allowed)}, got {getattr(self, key)!r}"
                )
        if not isinstance(self.shuffle, bool):
            raise ParameterError(f"shuffle: expected True or False, got {self.shuffle!r}")


class History(NamedTuple):
    """The learning history, one row per iteration 0 (before training) .. T.

    Attributes:
        iteration: (T + 1,) iteration numbers.
        loss: (T + 1,) E_v = Σ_i E_v^i summed over the teaching postures [m^2].
        subsystem_loss: (T + 1, n) E_v^i per subsystem [m^2].
        weights: (T + 1, n_w) the trainable weights of a Fig. 5 network [m], else None.
        validation_rmse: (T + 1, n) RMS position error per subsystem on the held-out postures [m],
            or None without a validation set.
    """

    iteration: torch.Tensor
    loss: torch.Tensor
    subsystem_loss: torch.Tensor
    weights: torch.Tensor | None
    validation_rmse: torch.Tensor | None


class TrainResult(NamedTuple):
    """What a training run returns (:func:`vanet.training.trainer.train`).

    Attributes:
        network: The trained network (still trainable; :func:`vanet.load_network` returns frozen
            ones).
        history: The learning history.
        targets: (n_w,) the values a Fig. 5 network's weights converge to [m], else None.
        out: The run directory the run was written to (``vanet train``), or None.
    """

    network: KinematicsNetwork
    history: History
    targets: torch.Tensor | None
    out: Path | None = None

    def weight_error(self) -> float:
        """max_p |w_p - target_p| after training [m] (Fig. 5 networks)."""
        if self.history.weights is None or self.targets is None:
            raise VanetError(f"a {self.network.kind!r} network has no weights with targets")
        return float((self.history.weights[-1] - self.targets).abs().max())


def evaluate(net: KinematicsNetwork, data: TeachingSet) -> torch.Tensor:
    """E_v^i (3) summed over the postures of ``data``: ``(n,)`` [m^2]."""
    with torch.no_grad():
        return 0.5 * (net(data.theta) - data.targets).pow(2).sum(dim=(0, 2))


def rmse(net: KinematicsNetwork, data: TeachingSet) -> torch.Tensor:
    """RMS distance between each subsystem's output and its virtual end-point: ``(n,)`` [m]."""
    with torch.no_grad():
        return (net(data.theta) - data.targets).pow(2).sum(dim=-1).mean(dim=0).sqrt()


def iterate(
    net: KinematicsNetwork,
    optimizer: torch.optim.Optimizer,
    data: TeachingSet,
    cfg: TrainOptions,
    generator: torch.Generator,
) -> None:
    """One learning iteration: every pattern once, a steepest-descent update per mini-batch."""
    n = data.theta.shape[0]
    order = torch.randperm(n, generator=generator) if cfg.shuffle else torch.arange(n)
    for idx in order.split(cfg.batch_size):
        loss = 0.5 * (net(data.theta[idx]) - data.targets[idx]).pow(2).sum()  # Σ_p Σ_i E_v^i
        optimizer.zero_grad(set_to_none=True)
        loss.backward()
        optimizer.step()


def make_optimizer(
    net: KinematicsNetwork, cfg: TrainOptions
) -> tuple[torch.optim.Optimizer, torch.optim.lr_scheduler.LRScheduler | None]:
    """The optimiser of ``cfg`` over the network's weights, and its learning-rate schedule."""
    optimizer: torch.optim.Optimizer
    if cfg.optimizer == "sgd":
        optimizer = torch.optim.SGD(net.parameters(), lr=cfg.lr, momentum=cfg.momentum)
    else:
        optimizer = torch.optim.Adam(net.parameters(), lr=cfg.lr)
    scheduler: torch.optim.lr_scheduler.LRScheduler | None = None
    if cfg.schedule == "cosine":
        scheduler = torch.optim.lr_scheduler.CosineAnnealingLR(optimizer, T_max=cfg.iterations)
    return optimizer, scheduler


class Recorder:
    """Collects the history rows and logs each to TensorBoard.

    Args:
        net: The network being trained.
        arm: The actual arm (a Fig. 5 network's weights are compared with its link lengths).
        data: The teaching set (E_v is evaluated on it).
        validation: The held-out set, or None.
        writer: A TensorBoard ``SummaryWriter``, or None.
        rows: The rows of a resumed run.
    """

    def __init__(self, net, arm, data, validation, writer, rows=None):
        self.net, self.data, self.validation, self.writer = net, data, validation, writer
        self.fig5 = isinstance(net, SinusoidalNetwork)
        self.targets = net.weight_targets(arm.lengths()) if self.fig5 else None
        self.labels = [f"{i}_{point_tag(p, net.n_joints)}" for i, p in enumerate(net.points, 1)]
        self.rows = rows or {"iteration": [], "loss": [], "subsystem_loss": []}

    def record(self, k: int) -> dict[str, torch.Tensor]:
        """Evaluate the network after iteration ``k``, keep the row and log it."""
        per = evaluate(self.net, self.data)
        row = {"iteration": torch.tensor(k), "loss": per.sum(), "subsystem_loss": per}
        if self.fig5:
            row["weights"] = self.net.weight.detach().clone()
        if self.validation is not None:
            row["validation_rmse"] = rmse(self.net, self.validation)
        for key, value in row.items():
            self.rows.setdefault(key, []).append(value)
        if self.writer is not None:
            self._log(k, row)
        return row

    def _log(self, k: int, row: dict[str, torch.Tensor]) -> None:
        def scalar(tag: str, value) -> None:  # float32: TensorBoard's default loader shows it
            self.writer.add_scalar(tag, float(value), k)

        scalar("loss/E_v", row["loss"])
        for label, v in zip(self.labels, row["subsystem_loss"]):
            scalar(f"loss/{label}", v)
        if self.fig5:
            for name, w, t in zip(self.net.weight_names, row["weights"], self.targets):
                scalar(f"weight/{name}", w)
                scalar(f"true/{name}", t)
            scalar("weight_error/max", (row["weights"] - self.targets).abs().max())
        if self.validation is not None:
            for label, v in zip(self.labels, row["validation_rmse"]):
                scalar(f"validation_rmse_mm/{label}", 1000 * v)

    def layout(self) -> dict:
        """TensorBoard custom-scalar charts: E_v with its terms, each weight with its target."""
        charts = {"E_v": ["Multiline", ["loss/E_v", *(f"loss/{x}" for x in self.labels)]]}
        layout = {"learning": charts}
        if self.fig5:
            layout["weights vs link lengths"] = {
                name: ["Multiline", [f"weight/{name}", f"true/{name}"]]
                for name in self.net.weight_names
            }
        return layout

    def state(self) -> dict[str, torch.Tensor]:
        """The rows so far, stacked (for checkpoints)."""
        return {k: torch.stack(v) for k, v in self.rows.items()}

    def history(self) -> History:
        """The rows so far as a :class:`History`."""
        s = self.state()
        return History(
            s["iteration"],
            s["loss"],
            s["subsystem_loss"],
            s.get("weights"),
            s.get("validation_rmse"),
        )


__all__ = [
    "History",
    "Recorder",
    "DTYPES",
    "TrainOptions",
    "TrainResult",
    "evaluate",
    "iterate",
    "make_optimizer",
    "rmse",
]
