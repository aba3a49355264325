"""Checkpoints of the training mode: a network's record with its optimiser state and iteration.

A checkpoint is a network file (:mod:`vanet.networks.persistence`: the network's kind,
constructor arguments and weights, and the arm it was trained for) with everything a resumed run
needs to continue bitwise beside it: the optimiser's and the schedule's state, the iteration, the
presentation order's random state, the history rows, and the training records it was made with
(:class:`~vanet.training.trainer.TrainOptions`, the data's
:class:`~vanet.training.teaching_data.DataConfig`; and the caller's own record of the run, such as
the resolved config of ``vanet train``, which vanet does not read to rebuild anything).
:func:`vanet.networks.persistence.load_network` (``vanet.load_network``) reads a checkpoint's
network.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

from vanet.errors import CheckpointError
from vanet.networks.persistence import read_payload, write_payload

#: The checkpoint file of a training run directory.
FILE = "checkpoint.pt"
#: What every checkpoint holds.
KEYS = (
    "network",
    "arm",
    "optimizer",
    "scheduler",
    "iteration",
    "rng",
    "history",
    "options",
    "data",
    "run",
)


def save_checkpoint(path: str | Path, payload: dict[str, Any]) -> None:
    """Write ``payload`` (with every key of :data:`KEYS`) to ``path`` atomically."""
    missing = [k for k in KEYS if k not in payload]
    if missing:
        raise CheckpointError(f"{path}: a checkpoint needs {', '.join(missing)}")
    write_payload(path, payload)


def read_checkpoint(path: str | Path) -> dict[str, Any]:
    """The payload of the checkpoint at ``path``; CheckpointError if missing, corrupt or foreign."""
    payload = read_payload(path)
    missing = [k for k in KEYS if k not in payload]
    if missing:
        raise CheckpointError(f"{path}: not a training checkpoint (no {', '.join(missing)})")
    return payload


__all__ = ["FILE", "KEYS", "read_checkpoint", "save_checkpoint"]
