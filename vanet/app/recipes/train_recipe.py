"""Training runs (``vanet train``): the config, its network, the run directory, checkpoints, resume.

A run directory holds ``config.yaml``, ``checkpoint.pt`` (every ``checkpoint_every`` iterations and
at the end, written atomically), TensorBoard events in ``tb/``, ``history.npz`` and
``learning_curve.png``. Training writes into ``runs/<name>/`` directly rather than a staging
directory, so that an interrupted run keeps its last checkpoint for ``--resume``; everything that
can be refused (config, arm, data, network, resumed checkpoint) is checked before anything is
written. The learning itself is :mod:`vanet.training.backprop`.
"""

from __future__ import annotations

import contextlib
import dataclasses
import sys
from pathlib import Path
from typing import Any, Literal

import matplotlib.pyplot as plt
import torch

from vanet.app.config import SceneConfig, check_scene, parse_config
from vanet.app.run_directory import InPlaceRun, run_in_place, write_failure
from vanet.app.signals import deferred
from vanet.arms.virtual import VirtualPoint
from vanet.errors import CheckpointError, VanetError
from vanet.io import save_npz, to_dict
from vanet.limits import MAX_COUNT
from vanet.networks import KinematicsNetwork, build
from vanet.training import backprop as training
from vanet.training.backprop import History, Recorder, TrainResult
from vanet.training.checkpoint import FILE, read_checkpoint, save_checkpoint, temporary, verify
from vanet.training.teaching_data import DataConfig, make_data
from vanet.viz import planar_plots as viz

#: The config section this command reads (``vanet info`` picks the schema by it).
SECTION = "training"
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
    """How to train (:class:`vanet.training.backprop.Settings`).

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


#: The schema of this command's configs.
SCHEMA = TrainConfig


def build_network(
    cfg: TrainConfig, arm: Any, generator: torch.Generator | None = None
) -> KinematicsNetwork:
    """The untrained network of ``cfg`` for ``arm``, initial weights drawn from ``generator``."""
    net = cfg.network
    return build(
        net.kind,
        cfg.virtual_points(),
        arm.n_joints,
        arm.task_dim,
        init=net.init,
        hidden=net.hidden,
        domain=cfg.data.domain(arm.limits()) if net.kind == "mlp" else None,
        generator=generator,
        dtype=DTYPES[cfg.training.dtype],
    )


def load_network(
    path: str | Path,
    arm: Any = None,
    points: tuple[VirtualPoint, ...] | list[VirtualPoint] | None = None,
    kind: str | None = None,
) -> KinematicsNetwork:
    """The trained network of a checkpoint, frozen (no gradients to its weights, eval mode).

    Args:
        path: The checkpoint file (``runs/<name>/checkpoint.pt``).
        arm: If given, the arm the network must have been trained for: the same number of joints,
            task dimension and link lengths.
        points: If given, the virtual end-points it must hold, in this order.
        kind: If given, the registry name it must have (``recursive``, ...).

    Returns:
        The network; its inputs may require gradients (the generation mode's δ = -∂E/∂θ).

    Raises:
        CheckpointError: The file is missing, corrupt or does not match ``arm``/``points``/``kind``.
    """
    payload = read_checkpoint(path)
    try:
        cfg = parse_config(payload["config"], TrainConfig, source=str(path))
        trained_arm = cfg.arm.build()
        net = build_network(cfg, trained_arm, torch.Generator())  # leaves the global RNG be
        net.load_state_dict(payload["network"])
    except (VanetError, RuntimeError, ValueError) as exc:
        first = str(exc).strip().splitlines()[0]
        raise CheckpointError(f"{path}: cannot rebuild its network ({first})") from exc
    verify(path, net, trained_arm, arm, points, kind)
    net.requires_grad_(False)
    return net.eval()


def checkpoint_payload(
    cfg: TrainConfig,
    net: KinematicsNetwork,
    optimizer: torch.optim.Optimizer | None = None,
    scheduler: Any = None,
    iteration: int = 0,
    generator: torch.Generator | None = None,
    history: dict[str, torch.Tensor] | None = None,
) -> dict[str, Any]:
    """A checkpoint of ``net`` trained by ``cfg`` (every key of :data:`vanet.training.checkpoint.KEYS`).

    With the optimiser, schedule, iteration, random state and history rows of a run, everything a
    resumed run needs to continue bitwise; without them, a network's checkpoint at iteration 0.
    """
    return {
        "kind": net.kind,
        "config": to_dict(cfg),
        "network": net.state_dict(),
        "optimizer": {} if optimizer is None else optimizer.state_dict(),
        "scheduler": None if scheduler is None else scheduler.state_dict(),
        "iteration": iteration,
        "rng": (torch.Generator() if generator is None else generator).get_state(),
        "history": {} if history is None else history,
    }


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
    optimizer, scheduler = training.make_optimizer(net, cfg.training)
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
    saved = start if resume else None
    try:
        with contextlib.ExitStack() as stack:
            run = None
            if out is not None:
                run = stack.enter_context(run_in_place(out, cfg, not resume, OUTPUTS))
            writer = None if run is None else _writer(run, payload, stack)
            rows = None if payload is None else {k: list(v) for k, v in payload["history"].items()}
            rec = Recorder(net, arm, data, validation, writer, rows)
            if payload is None:
                if writer is not None:
                    writer.add_custom_scalars(rec.layout())
                rec.record(0)
            checkpoint = None
            if run is not None:
                place = run

                def checkpoint(k: int) -> None:
                    nonlocal saved
                    state = checkpoint_payload(
                        cfg, net, optimizer, scheduler, k, generator, rec.state()
                    )
                    with deferred():  # a signal now: the message names this checkpoint
                        save_checkpoint(place.claim(FILE, temporary(FILE).name), state)
                        saved = k

            training.fit(
                net,
                optimizer,
                scheduler,
                data,
                cfg.training,
                generator,
                rec,
                start,
                checkpoint,
                progress,
            )
            if run is not None:
                _write_outputs(run, cfg, net, rec.history(), rec.targets)
    except KeyboardInterrupt:
        if out is not None:
            print(
                f"interrupted: {out} keeps {_held(saved)} (continue with --resume)", file=sys.stderr
            )
        raise
    except OSError as exc:
        if out is None:
            raise
        raise write_failure(out, exc, f"{out} keeps {_held(saved)}") from None
    return TrainResult(net, rec.history(), rec.targets, out)


#: What a training run writes into its run directory (besides ``config.yaml``).
OUTPUTS = (
    FILE,
    temporary(FILE).name,
    "tb",
    "history.npz",
    "history.json",
    "learning_curve.png",
)


def _held(saved: int | None) -> str:
    return "no checkpoint yet" if saved is None else f"the checkpoint of iteration {saved}"


def _writer(run: InPlaceRun, payload: dict | None, stack: contextlib.ExitStack) -> Any:
    """The run's TensorBoard writer in ``tb/``, closed with ``stack``."""
    from torch.utils.tensorboard import SummaryWriter  # deferred: slow to import, runs only

    # A session start in every events file: TensorBoard purges the steps a resumed run redoes
    # when it meets a second one (the first only marks the beginning).
    purge = 0 if payload is None else payload["iteration"] + 1
    writer = SummaryWriter(str(run.claim("tb")), purge_step=purge)
    stack.callback(writer.close)
    return writer


def _write_outputs(run: InPlaceRun, cfg, net, history: History, targets) -> None:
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
    save_npz(run.claim("history.npz", "history.json"), arrays, meta)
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
        path=run.claim("learning_curve.png"),
    )
    plt.close(fig)


def train_comparison(
    cfg: TrainConfig, out: str | Path | None = None, resume: bool = False, progress: bool = True
) -> dict[str, TrainResult]:
    """Fig. 6: train one run per kind in ``cfg.compare``, draw the learning curves on one log axis.

    Each run goes to ``out/<kind>/``; the figure to ``out/learning_curves.png``.
    """
    out = None if out is None else Path(out)
    results: dict[str, TrainResult] = {}
    with contextlib.ExitStack() as stack:
        run = None
        if out is not None:  # one run holding the nested runs of every kind
            names = (*cfg.compare, "learning_curves.png")
            run = stack.enter_context(run_in_place(out, cfg, not resume, names))
        for kind in cfg.compare:
            sub = dataclasses.replace(
                cfg, network=dataclasses.replace(cfg.network, kind=kind), compare=()
            )
            results[kind] = train(sub, None if run is None else run.claim(kind), resume, progress)
        if run is not None:
            curves = {
                f"{r.network.figure} ({k})": (r.history.iteration, r.history.loss)
                for k, r in results.items()
            }
            fig = viz.learning_curves(
                curves,
                title=f"Learning history ({cfg.name}, as Fig. 6)",
                path=run.claim("learning_curves.png"),
            )
            plt.close(fig)
    return results


__all__ = [
    "DTYPES",
    "SCHEMA",
    "SECTION",
    "NetworkConfig",
    "TrainConfig",
    "TrainingConfig",
    "build_network",
    "checkpoint_payload",
    "load_network",
    "train",
    "train_comparison",
]
