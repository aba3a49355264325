"""Training runs (``vanet train``): the config, its network, the run directory, checkpoints, resume.

A run directory holds ``config.yaml``, ``checkpoint.pt`` (every ``checkpoint_every`` iterations and
at the end, written atomically), TensorBoard events in ``tb/``, ``history.npz`` and
``learning_curve.png``. Training writes into ``runs/<name>/`` directly rather than a staging
directory, so that an interrupted run keeps its last checkpoint to resume from; everything that
can be refused (config, arm, data, network, resumed checkpoint) is checked before anything is
written. The run itself is :class:`vanet.training.trainer.Trainer` (``vanet.train``).
"""

from __future__ import annotations

import contextlib
import dataclasses
from pathlib import Path
from typing import Literal

import matplotlib.pyplot as plt

from vanet.app.config import SceneConfig, check_scene
from vanet.app.run_directory import InPlaceRun, run_in_place, write_failure
from vanet.errors import CheckpointError, ParameterError
from vanet.io import save_npz, to_dict
from vanet.limits import MAX_COUNT
from vanet.networks.persistence import temporary
from vanet.training.backprop import History, TrainOptions, TrainResult
from vanet.training.checkpoint import FILE, read_checkpoint
from vanet.training.teaching_data import DataConfig
from vanet.training.trainer import NetworkOptions, Trainer, differences
from vanet.viz import planar_plots as viz

#: The config section this command reads (``vanet info`` picks the schema by it).
SECTION = "training"


@dataclasses.dataclass(frozen=True)
class TrainConfig(SceneConfig):
    """A training run (``vanet train``): a scene, and the network, data and settings to train.

    Attributes:
        name: Run name; outputs go to ``runs/<name>/``.
        arm: The actual arm.
        points: One virtual end-point per subsystem.
        theta0: Not used by training (``vanet info`` analyses the set at it).
        network: The network section (:class:`vanet.training.trainer.NetworkOptions`).
        data: The teaching data section (:class:`vanet.training.teaching_data.DataConfig`).
        training: The training section (:class:`vanet.training.backprop.TrainOptions`).
        compare: If given, train one run per listed network kind into ``runs/<name>/<kind>/``
            (overriding ``network.kind``) and draw their learning curves on one log axis (Fig. 6).
    """

    network: NetworkOptions = NetworkOptions()
    data: DataConfig = DataConfig()
    training: TrainOptions = TrainOptions()
    compare: tuple[Literal["mlp", "cumulative", "recursive"], ...] = ()

    def check(self) -> None:
        """Points on the chain, Fig. 5 networks on planar position arms, postures within limits."""
        check_scene(self)
        if len(set(self.compare)) != len(self.compare):
            raise ParameterError(f"compare: network kinds repeat, got {list(self.compare)}")
        planar = self.arm.backend == "analytic" and not self.arm.orientation
        fig5 = [k for k in (self.compare or (self.network.kind,)) if k != "mlp"]
        if fig5 and not planar:
            key = "compare" if self.compare else "network.kind"
            raise ParameterError(
                f"{key}: {fig5[0]!r} (Fig. 5) needs a planar arm with position coordinates "
                "(arm.backend: analytic, arm.orientation: false)"
            )
        d = self.data
        span = {"grid": d.grid, "random": d.range or ()}[d.sampling]
        if d.sampling == "grid" and len(d.grid) ** self.arm.n_joints > MAX_COUNT:
            raise ParameterError(
                f"data.grid: {len(d.grid)}^{self.arm.n_joints} postures exceed {MAX_COUNT:.0e}"
            )
        for j, lk in enumerate(self.arm.links, start=1):
            lo, hi = lk.limits
            for v in span:
                if not lo <= v <= hi:
                    key = "data.grid" if d.sampling == "grid" else "data.range"
                    raise ParameterError(
                        f"{key}: {v:g} rad is outside joint {j}'s limits [{lo:g}, {hi:g}]"
                    )


#: The schema of this command's configs.
SCHEMA = TrainConfig


def _check_resumable(path: Path, payload: dict, cfg: TrainConfig) -> None:
    """Refuse to resume from a checkpoint of another config (``iterations`` may grow).

    The checkpoint's ``run`` record is the config it was trained with (None: a run started in
    Python, which the trainer's own check compares).
    """
    if payload["run"] is None:
        return
    free = {"name", "theta0", "training.checkpoint_every"}
    if cfg.training.schedule == "constant":
        free.add("training.iterations")
    for key, old, new in differences(payload["run"], to_dict(cfg)):
        if key not in free:
            raise CheckpointError(
                f"{path}: was trained with {key} = {old!r}, not {new!r}; resuming needs the "
                "same config"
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
    out = None if out is None else Path(out)
    if resume:
        if out is None:
            raise CheckpointError("resume needs a run directory (out)")
        _check_resumable(out / FILE, read_checkpoint(out / FILE), cfg)
    job = Trainer(
        cfg.arm.build(),
        cfg.virtual_points(),
        cfg.training,
        cfg.network,
        cfg.data,
        checkpoint=None if out is None else out / FILE,
        resume=resume,
        record=to_dict(cfg),
    )
    try:
        with contextlib.ExitStack() as stack:
            run = None
            if out is not None:
                run = stack.enter_context(run_in_place(out, cfg, not resume, OUTPUTS))
                run.claim(FILE, temporary(FILE).name, "tb")  # the trainer writes them
            result = job.run(None if run is None else run.path / "tb", progress)
            if run is not None:
                _write_outputs(run, cfg, result.network, result.history, result.targets)
    except KeyboardInterrupt as exc:
        if out is not None:  # what the interrupted run left, for the one who reports it
            exc.kept = f"{out} keeps {_kept(out)}"  # type: ignore[attr-defined]
        raise
    except OSError as exc:  # e.g. the disk is full
        if out is None:
            raise
        raise write_failure(out, exc, f"{out} keeps {_kept(out)}") from None
    return result._replace(out=out)


#: What a training run writes into its run directory (besides ``config.yaml``).
OUTPUTS = (FILE, temporary(FILE).name, "tb", "history.npz", "history.json", "learning_curve.png")


def _kept(out: Path) -> str:
    """Which checkpoint the run directory ``out`` holds, read from the file itself."""
    try:
        return f"the checkpoint of iteration {read_checkpoint(out / FILE)['iteration']}"
    except CheckpointError:
        return "no checkpoint yet"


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


__all__ = ["SCHEMA", "SECTION", "TrainConfig", "train", "train_comparison"]
