"""A training run (Sec. III-A.1, III-C.1): the teaching data, the network, the iterations, checkpoints.

:func:`train` is the one call: the networks of an arm's subsystems at ``points`` learn their
virtual arms' kinematics from the teaching data, with the options of a
:class:`~vanet.training.backprop.TrainOptions`::

    result = vanet.train(arm, points, vanet.TrainOptions(iterations=100))
    result.network  # the trained network (Fig. 5(b) by default)

:class:`Trainer` is the same run in two steps, building and checking everything (the data, the
network, the optimiser, a resumed checkpoint) before :meth:`Trainer.run` writes anything: the
order ``vanet train`` needs. One random generator, seeded by ``options.seed``, draws the initial
weights and then the presentation order, so a run is reproducible bitwise, and a resumed one
continues the same arithmetic (the checkpoint holds the generator's state).
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Iterator, Mapping, Sequence
from pathlib import Path
from typing import Any, Literal

import torch

from vanet.arms.virtual import VirtualPoint
from vanet.errors import CheckpointError, ParameterError
from vanet.limits import MAX_COUNT
from vanet.networks import TRAINABLE, KinematicsNetwork, build
from vanet.networks.persistence import arm_record, network_record
from vanet.progress import bar as progress_bar
from vanet.training import backprop
from vanet.training.backprop import DTYPES, Recorder, TrainOptions, TrainResult
from vanet.training.checkpoint import read_checkpoint, save_checkpoint
from vanet.training.teaching_data import DataConfig, make_data


@dataclasses.dataclass(frozen=True)
class NetworkOptions:
    """Which subsystem network to train.

    Attributes:
        kind: ``mlp`` (Fig. 3), ``cumulative`` (Fig. 5(a)) or ``recursive`` (Fig. 5(b)).
        init: (low, high): the Fig. 5 weights start uniform in [low, high) [m] (the paper: [0, 1]).
        hidden: Hidden layer widths of the Fig. 3 network.

    Raises:
        ParameterError: A value out of its range (the error names the field).
    """

    kind: Literal["mlp", "cumulative", "recursive"] = "recursive"
    init: tuple[float, float] = (0.0, 1.0)
    hidden: tuple[int, ...] = (64, 64)

    def __post_init__(self) -> None:
        self.check()

    def check(self) -> None:
        """A trainable kind, an init range with low < high, hidden layers of width >= 1."""
        if self.kind not in TRAINABLE:
            raise ParameterError(f"kind: must be one of {', '.join(TRAINABLE)}, got {self.kind!r}")
        if len(self.init) != 2 or not all(math.isfinite(v) for v in self.init):
            raise ParameterError(f"init: expected (low, high), finite, got {list(self.init)}")
        if not self.init[0] < self.init[1]:
            raise ParameterError(f"init: low must be < high, got {list(self.init)}")
        if not self.hidden or min(self.hidden) < 1:
            raise ParameterError(f"hidden: needs layers of width >= 1, got {list(self.hidden)}")
        if max(self.hidden) ** 2 > MAX_COUNT:
            raise ParameterError(
                f"hidden: layers wider than {int(MAX_COUNT**0.5)}, got {list(self.hidden)}"
            )

    def build(
        self,
        arm: Any,
        points: Sequence[VirtualPoint],
        domain: torch.Tensor | None = None,
        dtype: torch.dtype = torch.float64,
        generator: torch.Generator | None = None,
    ) -> KinematicsNetwork:
        """The untrained network for ``arm``'s subsystems at ``points``.

        Args:
            arm: The actual arm (its joints and task dimension size the network).
            points: The virtual end-points, one output each.
            domain: (m, 2) the teaching postures' box [rad], which the Fig. 3 network's input
                units scale to [-1, 1] (ignored by the Fig. 5 networks).
            dtype: Dtype of the weights.
            generator: Source of the initial weights.
        """
        return build(
            self.kind,
            points,
            arm.n_joints,
            arm.task_dim,
            init=self.init,
            hidden=self.hidden,
            domain=domain if self.kind == "mlp" else None,
            generator=generator,
            dtype=dtype,
        )


def plain(value: Any) -> Any:
    """``value`` with every tuple a list, recursively (records compare equal after a round trip)."""
    if isinstance(value, dict):
        return {k: plain(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [plain(v) for v in value]
    return value


def differences(old: Any, new: Any, key: str = "") -> Iterator[tuple[str, Any, Any]]:
    """Yield ``(key, old, new)`` for every leaf where two nested dicts differ."""
    if isinstance(old, dict) and isinstance(new, dict):
        for k in dict.fromkeys([*old, *new]):
            yield from differences(old.get(k), new.get(k), f"{key}.{k}" if key else k)
    elif old != new:
        yield key, old, new


class Trainer:
    """A training run of the networks of an arm's subsystems, built and checked, not yet run.

    Args:
        arm: The actual arm (its kinematics give the teaching signals, its limits the domain).
        points: The virtual end-points, one subsystem each.
        options: How to train (None: ``TrainOptions()``, the paper's settings).
        network: Which network (None: ``NetworkOptions()``, Fig. 5(b)).
        data: The teaching postures (None: ``DataConfig()``, the paper's 5^m grid).
        checkpoint: The checkpoint file written every ``options.checkpoint_every`` iterations and
            after the last (atomically), or None.
        resume: Continue from ``checkpoint``: the same arm, points, network, data and options
            (``iterations`` may grow with a constant learning rate; ``checkpoint_every`` may
            change), bitwise as if never interrupted.
        record: The caller's own record of the run, kept in the checkpoint (e.g. the resolved
            config of ``vanet train``); plain data, never read back by vanet.

    Attributes:
        network: The network being trained.
        saved: The iteration the checkpoint file holds (None: none written yet).

    Raises:
        ParameterError: A bad argument (the error names it).
        CheckpointError: ``resume`` without a usable checkpoint of the same run.
    """

    def __init__(
        self,
        arm: Any,
        points: Sequence[VirtualPoint],
        options: TrainOptions | None = None,
        network: NetworkOptions | None = None,
        data: DataConfig | None = None,
        *,
        checkpoint: str | Path | None = None,
        resume: bool = False,
        record: Mapping[str, Any] | None = None,
    ):
        options = TrainOptions() if options is None else options
        network = NetworkOptions() if network is None else network
        data = DataConfig() if data is None else data
        for name, value, cls in (
            ("options", options, TrainOptions),
            ("network", network, NetworkOptions),
            ("data", data, DataConfig),
        ):
            if not isinstance(value, cls):
                raise ParameterError(f"{name}: expected a {cls.__name__}, got {value!r}")
        points = tuple(points)
        if not points:
            raise ParameterError("points: give at least one virtual end-point (one per subsystem)")
        self.arm, self.points = arm, points
        self.options, self.network_options, self.data_options = options, network, data
        self.record = None if record is None else plain(dict(record))
        dtype = DTYPES[options.dtype]
        self.data, self.validation = make_data(data, arm, points, dtype)
        self.generator = torch.Generator().manual_seed(options.seed)
        self.network = network.build(arm, points, data.domain(arm.limits()), dtype, self.generator)
        self.optimizer, self.scheduler = backprop.make_optimizer(self.network, options)
        self.checkpoint = None if checkpoint is None else Path(checkpoint)
        self.resumed = bool(resume)
        self.saved: int | None = None
        self._rows: dict[str, list[torch.Tensor]] | None = None
        if self.resumed:
            if self.checkpoint is None:
                raise ParameterError("checkpoint: resuming needs the checkpoint to resume from")
            payload = read_checkpoint(self.checkpoint)
            self._check_resumable(payload)
            self.network.load_state_dict(payload["network"]["state"])
            self.optimizer.load_state_dict(payload["optimizer"])
            if self.scheduler is not None:
                self.scheduler.load_state_dict(payload["scheduler"])
            self.generator.set_state(payload["rng"])
            self.saved = payload["iteration"]
            self._rows = {k: list(v) for k, v in payload["history"].items()}

    @property
    def start(self) -> int:
        """The iterations already done (those of a resumed checkpoint)."""
        return self.saved if self.resumed and self.saved is not None else 0

    def _records(self) -> dict[str, Any]:
        """What a checkpoint records of the run, to compare on resuming."""
        net = network_record(self.network)
        return {
            "network": {"kind": net["kind"], "arguments": net["arguments"]},
            "arm": arm_record(self.arm),
            "options": plain(dataclasses.asdict(self.options)),
            "data": plain(dataclasses.asdict(self.data_options)),
        }

    def _check_resumable(self, payload: dict[str, Any]) -> None:
        """Refuse to resume a checkpoint of another run (``iterations`` may grow)."""
        free = {"options.checkpoint_every"}
        if self.options.schedule == "constant":
            free.add("options.iterations")
        old = {
            "network": {k: payload["network"][k] for k in ("kind", "arguments")},
            **{k: payload[k] for k in ("arm", "options", "data")},
        }
        for key, was, now in differences(plain(old), self._records()):
            if key not in free:
                raise CheckpointError(
                    f"{self.checkpoint}: was trained with {key} = {was!r}, not {now!r}; "
                    "resuming needs the same run"
                )
        if payload["iteration"] > self.options.iterations:
            raise CheckpointError(
                f"{self.checkpoint}: is at iteration {payload['iteration']}, past iterations = "
                f"{self.options.iterations}"
            )

    def payload(self, iteration: int, recorder: Recorder) -> dict[str, Any]:
        """The checkpoint of the run after ``iteration`` (every key of the checkpoint format)."""
        return {
            **self._records(),
            "network": network_record(self.network),
            "optimizer": self.optimizer.state_dict(),
            "scheduler": None if self.scheduler is None else self.scheduler.state_dict(),
            "iteration": iteration,
            "rng": self.generator.get_state(),
            "history": recorder.state(),
            "run": self.record,
        }

    def run(self, tensorboard: str | Path | None = None, progress: bool = False) -> TrainResult:
        """Iterations ``start + 1`` .. ``options.iterations``, each recorded (call it once).

        Args:
            tensorboard: A directory for TensorBoard events (E_v and its terms per iteration,
                each Fig. 5 weight beside its link length), or None.
            progress: Show a progress bar on stderr.

        Returns:
            The trained network, its history and the weights' targets.
        """
        writer = None
        if tensorboard is not None:
            from torch.utils.tensorboard import SummaryWriter  # deferred: slow to import

            # A session start in every events file: TensorBoard purges the steps a resumed run
            # redoes when it meets a second one (the first only marks the beginning).
            purge = self.start + 1 if self.resumed else 0
            writer = SummaryWriter(str(tensorboard), purge_step=purge)
        try:
            net, opt = self.network, self.options
            rec = Recorder(net, self.arm, self.data, self.validation, writer, self._rows)
            if not self.resumed:
                if writer is not None:
                    writer.add_custom_scalars(rec.layout())
                rec.record(0)
            bar = progress_bar(
                desc=f"train {net.kind}", total=opt.iterations, initial=self.start, enabled=progress
            )
            with bar:
                for k in range(self.start + 1, opt.iterations + 1):
                    backprop.iterate(net, self.optimizer, self.data, opt, self.generator)
                    if self.scheduler is not None:
                        self.scheduler.step()
                    row = rec.record(k)
                    bar.update(1)
                    bar.set_postfix(E_v=f"{float(row['loss']):.3g}")
                    last = k % opt.checkpoint_every == 0 or k == opt.iterations
                    if self.checkpoint is not None and last:
                        save_checkpoint(self.checkpoint, self.payload(k, rec))
                        self.saved = k
        finally:
            if writer is not None:
                writer.close()
        return TrainResult(net, rec.history(), rec.targets)


def train(
    arm: Any,
    points: Sequence[VirtualPoint],
    options: TrainOptions | None = None,
    network: NetworkOptions | None = None,
    data: DataConfig | None = None,
    *,
    tensorboard: str | Path | None = None,
    checkpoint: str | Path | None = None,
    resume: bool = False,
    progress: bool = False,
) -> TrainResult:
    """Train the networks of ``arm``'s subsystems at ``points``: ``Trainer(...).run(...)``.

    Args:
        arm: The actual arm (:class:`~vanet.arms.PlanarArm` or ``ChainArm``).
        points: The virtual end-points, one subsystem each.
        options: How to train (:class:`~vanet.training.backprop.TrainOptions`; None: the
            paper's settings).
        network: Which network (:class:`NetworkOptions`; None: Fig. 5(b)).
        data: The teaching postures (:class:`~vanet.training.teaching_data.DataConfig`; None:
            the paper's grid).
        tensorboard: A directory for TensorBoard events, or None.
        checkpoint: A checkpoint file written as training goes, or None.
        resume: Continue from ``checkpoint`` (the same run).
        progress: Show a progress bar on stderr.

    Returns:
        The :class:`~vanet.training.backprop.TrainResult`: the trained network, its history and
        the weights' targets.
    """
    job = Trainer(arm, points, options, network, data, checkpoint=checkpoint, resume=resume)
    return job.run(tensorboard, progress)


__all__ = ["NetworkOptions", "Trainer", "differences", "plain", "train"]
