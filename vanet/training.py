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

A run directory holds ``config.yaml``, ``checkpoint.pt`` (every ``checkpoint_every`` iterations and
at the end, written atomically), TensorBoard events in ``tb/``, ``history.npz`` and
``learning_curve.png``. Training writes into ``runs/<name>/`` directly rather than a staging
directory, so that an interrupted run keeps its last checkpoint for ``--resume``; everything that
can be refused (config, arm, data, network, resumed checkpoint) is checked before anything is
written.
"""

from __future__ import annotations

import contextlib
import dataclasses
import sys
from pathlib import Path
from typing import Literal, NamedTuple

import matplotlib.pyplot as plt
import torch
from torch.utils.tensorboard import SummaryWriter
from tqdm import tqdm

from vanet import viz
from vanet.checkpoint import FILE, read_checkpoint, save_checkpoint
from vanet.config import MAX_COUNT, SceneConfig, check_scene, to_dict
from vanet.data import DataConfig, TeachingSet, make_data
from vanet.errors import CheckpointError
from vanet.io import open_run, run_directory, save_npz
from vanet.networks import NETWORKS, KinematicsNetwork, MLPNetwork, SinusoidalNetwork
from vanet.networks.cumulative import point_tag

DTYPES = {"float64": torch.float64, "float32": torch.float32}


@dataclasses.dataclass(frozen=True)
class NetworkConfig:
    """Which subsystem network to train.

    Attributes:
        kind: ``mlp`` (Fig. 3), ``cumulative`` (Fig. 5(a)) or ``recursive`` (Fig. 5(b)).
        init: (low, high): the Fig. 5 weights start uniform in [low, high) [m] (the paper: [0, 1]).
        hidden: Hidden layer widths of the Fig. 3 network.
    """

    kind: Literal["mlp", "cumulative", "recursive"] = "recursive"
    init: tuple[float, float] = (0.0, 1.0)
    hidden: tuple[int, ...] = (64, 64)

    def check(self) -> None:
        """Refuse an empty init range and empty or zero-width hidden layers."""
        if not self.init[0] < self.init[1]:
            raise ValueError(f"init: low must be < high, got {list(self.init)}")
        if not self.hidden or min(self.hidden) < 1:
            raise ValueError(f"hidden: needs layers of width >= 1, got {list(self.hidden)}")
        if max(self.hidden) ** 2 > MAX_COUNT:
            raise ValueError(
                f"hidden: layers wider than {int(MAX_COUNT**0.5)}, got {list(self.hidden)}"
            )


@dataclasses.dataclass(frozen=True)
class TrainingConfig:
    """How to train.

    Attributes:
        iterations: Passes over the teaching postures.
        lr: Learning rate per pattern (the update is lr times the gradient of E_v summed over a
            mini-batch) for ``sgd``; Adam's step size for ``adam``.
        momentum: Momentum term α of the generalised delta rule (``sgd`` only).
        optimizer: ``sgd`` (steepest descent, the paper's back-propagation) or ``adam``.
        schedule: ``constant`` learning rate, or ``cosine`` decay to 0 over the iterations.
        batch_size: Patterns per update (1: per-pattern updates; all: one batch update).
        shuffle: Present the patterns in a fresh random order each iteration.
        seed: Seed of the initial weights and of the presentation order.
        dtype: Dtype of the weights and data.
        checkpoint_every: Write a checkpoint every this many iterations (and at the end).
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

    def check(self) -> None:
        """Refuse non-positive counts and rates and a momentum outside [0, 1)."""
        for key in ("iterations", "batch_size", "checkpoint_every"):
            if getattr(self, key) < 1:
                raise ValueError(f"{key}: must be >= 1, got {getattr(self, key)}")
        if not self.lr > 0:
            raise ValueError(f"lr: must be > 0, got {self.lr}")
        if not 0 <= self.momentum < 1:
            raise ValueError(f"momentum: must be in [0, 1), got {self.momentum}")


@dataclasses.dataclass(frozen=True)
class TrainConfig(SceneConfig):
    """A training run (``vanet train``): a scene, and the network, data and settings to train.

    Attributes:
        name: Run name; outputs go to ``runs/<name>/``.
        arm: The actual arm.
        points: One virtual end-point per subsystem.
        theta0: Not used by training (``vanet info`` analyses the set at it).
        network: The network section.
        data: The teaching data section.
        training: The training section.
        compare: If given, train one run per listed network kind into ``runs/<name>/<kind>/``
            (overriding ``network.kind``) and draw their learning curves on one log axis (Fig. 6).
    """

    network: NetworkConfig = NetworkConfig()
    data: DataConfig = DataConfig()
    training: TrainingConfig = TrainingConfig()
    compare: tuple[Literal["mlp", "cumulative", "recursive"], ...] = ()

    def check(self) -> None:
        """Points on the chain, Fig. 5 networks on planar position arms, postures within limits."""
        check_scene(self)
        if len(set(self.compare)) != len(self.compare):
            raise ValueError(f"compare: network kinds repeat, got {list(self.compare)}")
        planar = self.arm.backend == "analytic" and not self.arm.orientation
        fig5 = [k for k in (self.compare or (self.network.kind,)) if k != "mlp"]
        if fig5 and not planar:
            key = "compare" if self.compare else "network.kind"
            raise ValueError(
                f"{key}: {fig5[0]!r} (Fig. 5) needs a planar arm with position coordinates "
                "(arm.backend: analytic, arm.orientation: false)"
            )
        d = self.data
        span = {"grid": d.grid, "random": d.range or ()}[d.sampling]
        if d.sampling == "grid" and len(d.grid) ** self.arm.n_joints > MAX_COUNT:
            raise ValueError(
                f"data.grid: {len(d.grid)}^{self.arm.n_joints} postures exceed {MAX_COUNT:.0e}"
            )
        for j, lk in enumerate(self.arm.links, start=1):
            lo, hi = lk.limits
            for v in span:
                if not lo <= v <= hi:
                    key = "data.grid" if d.sampling == "grid" else "data.range"
                    raise ValueError(
                        f"{key}: {v:g} rad is outside joint {j}'s limits [{lo:g}, {hi:g}]"
                    )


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
    """What :func:`train` returns.

    Attributes:
        network: The trained network (still trainable; :func:`vanet.checkpoint.load_network`
            returns frozen ones).
        history: The learning history.
        targets: (n_w,) the values a Fig. 5 network's weights converge to [m], else None.
        out: The run directory, or None.
    """

    network: KinematicsNetwork
    history: History
    targets: torch.Tensor | None
    out: Path | None

    def weight_error(self) -> float:
        """max_p |w_p - target_p| after training [m] (Fig. 5 networks)."""
        return float((self.history.weights[-1] - self.targets).abs().max())


def build_network(
    cfg: TrainConfig, arm, generator: torch.Generator | None = None
) -> KinematicsNetwork:
    """The untrained network of ``cfg`` for ``arm``, initial weights drawn from ``generator``."""
    points = cfg.virtual_points()
    dtype = DTYPES[cfg.training.dtype]
    if cfg.network.kind == "mlp":
        domain = cfg.data.domain(arm.limits())
        return MLPNetwork(
            points, arm.n_joints, arm.task_dim, cfg.network.hidden, domain, generator, dtype
        )
    cls = NETWORKS[cfg.network.kind]
    return cls(points, arm.n_joints, arm.task_dim, cfg.network.init, generator, dtype)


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
    cfg: TrainingConfig,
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


def _optimizer(net: KinematicsNetwork, cfg: TrainingConfig):
    if cfg.optimizer == "sgd":
        optimizer = torch.optim.SGD(net.parameters(), lr=cfg.lr, momentum=cfg.momentum)
    else:
        optimizer = torch.optim.Adam(net.parameters(), lr=cfg.lr)
    scheduler = None
    if cfg.schedule == "cosine":
        scheduler = torch.optim.lr_scheduler.CosineAnnealingLR(optimizer, T_max=cfg.iterations)
    return optimizer, scheduler


def _differences(old, new, key: str = ""):
    """Yield ``(key, old, new)`` for every leaf where two config dicts differ."""
    if isinstance(old, dict) and isinstance(new, dict):
        for k in dict.fromkeys([*old, *new]):
            yield from _differences(old.get(k), new.get(k), f"{key}.{k}" if key else k)
    elif old != new:
        yield key, old, new


def _check_resumable(path: Path, payload: dict, cfg: TrainConfig) -> None:
    """Refuse to resume from a checkpoint of another config (``iterations`` may grow)."""
    free = {"name", "theta0", "training.checkpoint_every"}
    if cfg.training.schedule == "constant":
        free.add("training.iterations")
    for key, old, new in _differences(payload["config"], to_dict(cfg)):
        if key not in free:
            raise CheckpointError(
                f"{path}: was trained with {key} = {old!r}, not {new!r}; --resume needs the same "
                "config"
            )
    if payload["iteration"] > cfg.training.iterations:
        raise CheckpointError(
            f"{path}: is at iteration {payload['iteration']}, past training.iterations = "
            f"{cfg.training.iterations}"
        )


class _Recorder:
    """Collects the history rows and logs each to TensorBoard."""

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
        def scalar(tag: str, value) -> None:
            self.writer.add_scalar(tag, float(value), k, new_style=True, double_precision=True)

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


def _payload(cfg, net, optimizer, scheduler, k, generator, rec) -> dict:
    """The checkpoint of iteration ``k``: everything a resumed run needs to continue bitwise."""
    return {
        "kind": net.kind,
        "config": to_dict(cfg),
        "network": net.state_dict(),
        "optimizer": optimizer.state_dict(),
        "scheduler": None if scheduler is None else scheduler.state_dict(),
        "iteration": k,
        "rng": generator.get_state(),
        "history": rec.state(),
    }


def train(
    cfg: TrainConfig, out: str | Path | None = None, resume: bool = False, progress: bool = True
) -> TrainResult:
    """Train the subsystem networks of ``cfg``; with ``out``, write a run directory there.

    Args:
        cfg: The run's config (``compare`` is ignored: see :func:`train_comparison`).
        out: The run directory (None: write nothing, log nothing).
        resume: Continue from ``out``'s checkpoint (same config; ``iterations`` may be larger).
        progress: Show a progress bar on stderr.

    Returns:
        The trained network, its history and the weights' targets.

    Raises:
        CheckpointError: ``resume`` without a usable checkpoint of the same config.
    """
    arm = cfg.arm.build()
    data, validation = make_data(cfg.data, arm, cfg.virtual_points(), DTYPES[cfg.training.dtype])
    generator = torch.Generator().manual_seed(cfg.training.seed)
    net = build_network(cfg, arm, generator)
    optimizer, scheduler = _optimizer(net, cfg.training)
    out = None if out is None else Path(out)
    payload = None
    if resume:
        if out is None:
            raise CheckpointError("--resume needs a run directory")
        payload = read_checkpoint(out / FILE)
        _check_resumable(out / FILE, payload, cfg)
        net.load_state_dict(payload["network"])
        optimizer.load_state_dict(payload["optimizer"])
        if scheduler is not None:
            scheduler.load_state_dict(payload["scheduler"])
        generator.set_state(payload["rng"])
    start = payload["iteration"] if payload is not None else 0
    writer, run = None, contextlib.nullcontext()
    if out is not None:
        open_run(out, fresh=not resume)
        # A session start in every events file: TensorBoard purges the steps a resumed run redoes
        # when it meets a second one (the first only marks the beginning).
        writer = SummaryWriter(str(out / "tb"), purge_step=start + 1 if resume else 0)
        run = run_directory(out, cfg, keep=True, fresh=False)  # opened (and cleared) above
    rows = None if payload is None else {k: list(v) for k, v in payload["history"].items()}
    rec = _Recorder(net, arm, data, validation, writer, rows)
    if payload is None:
        if writer is not None:
            writer.add_custom_scalars(rec.layout())
        rec.record(0)
    iterations = cfg.training.iterations
    bar = tqdm(
        total=iterations,
        initial=start,
        desc=f"train {net.kind}",
        file=sys.stderr,
        disable=not progress,
        leave=False,
    )
    saved = start if resume else None
    try:
        with run:
            for k in range(start + 1, iterations + 1):
                iterate(net, optimizer, data, cfg.training, generator)
                if scheduler is not None:
                    scheduler.step()
                row = rec.record(k)
                bar.update(1)
                bar.set_postfix(E_v=f"{float(row['loss']):.3g}")
                if out is not None and (k % cfg.training.checkpoint_every == 0 or k == iterations):
                    save_checkpoint(
                        out / FILE, _payload(cfg, net, optimizer, scheduler, k, generator, rec)
                    )
                    saved = k
            if out is not None:
                _write_outputs(out, cfg, net, rec.history(), rec.targets)
    except KeyboardInterrupt:
        if out is not None:
            held = "no checkpoint yet" if saved is None else f"the checkpoint of iteration {saved}"
            bar.write(f"interrupted: {out} keeps {held} (continue with --resume)", file=sys.stderr)
        raise
    finally:
        bar.close()
        if writer is not None:
            writer.close()
    return TrainResult(net, rec.history(), rec.targets, out)


def _write_outputs(out: Path, cfg, net, history: History, targets) -> None:
    """history.npz (+ .json) and learning_curve.png of a finished run."""
    arrays = {k: v for k, v in history._asdict().items() if v is not None}
    meta = {
        "config": to_dict(cfg),
        "kind": net.kind,
        "points": [p.label(net.n_joints) for p in net.points],
    }
    if targets is not None:
        arrays["targets"] = targets
        meta["weight_names"] = list(net.weight_names)
    save_npz(out / "history.npz", arrays, meta)
    series = {"E_v [m²]": history.loss, "E_v^i [m²]": history.subsystem_loss}
    if targets is not None:
        series["max |w − w*| [m]"] = (history.weights - targets).abs().max(dim=-1).values
    if history.validation_rmse is not None:
        series["validation RMS [mm]"] = 1000 * history.validation_rmse
    fig = viz.curves(
        history.iteration,
        series,
        xlabel="learning iterations",
        log=tuple(series),
        title=f"{net.figure} learning history ({cfg.name})",
        path=out / "learning_curve.png",
    )
    plt.close(fig)


def train_comparison(
    cfg: TrainConfig, out: str | Path | None = None, resume: bool = False, progress: bool = True
) -> dict[str, TrainResult]:
    """Fig. 6: train one run per kind in ``cfg.compare``, draw the learning curves on one log axis.

    Each run goes to ``out/<kind>/``; the figure to ``out/learning_curves.png``.
    """
    out = None if out is None else Path(out)
    results = {}
    with contextlib.nullcontext() if out is None else run_directory(out, cfg, True, not resume):
        for kind in cfg.compare:
            sub = dataclasses.replace(
                cfg, network=dataclasses.replace(cfg.network, kind=kind), compare=()
            )
            results[kind] = train(sub, None if out is None else out / kind, resume, progress)
        if out is not None:
            curves = {
                f"{NETWORKS[k].figure} ({k})": (r.history.iteration, r.history.loss)
                for k, r in results.items()
            }
            fig = viz.learning_curves(
                curves,
                title=f"Learning history ({cfg.name}, as Fig. 6)",
                path=out / "learning_curves.png",
            )
            plt.close(fig)
    return results


__all__ = [
    "DTYPES",
    "History",
    "NetworkConfig",
    "TrainConfig",
    "TrainResult",
    "TrainingConfig",
    "build_network",
    "evaluate",
    "iterate",
    "rmse",
    "train",
    "train_comparison",
]
