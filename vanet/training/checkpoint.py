"""Checkpoints of the training mode: a trained network with its config, optimiser state and iteration.

A checkpoint file is a header line, the SHA-256 of the payload and the payload written by
``torch.save`` (tensors, numbers, strings only; read back with ``weights_only=True``). It is written
to a temporary file beside the target and renamed into place (``os.replace``), so an interruption
leaves either the previous checkpoint or the new one, never half of one. Reading refuses a file
that is truncated, modified or not a checkpoint, and :func:`verify` a network whose arm, points or
kind differ from what the caller expects, each with one line naming the file. Rebuilding the network
from the config a checkpoint holds is :func:`vanet.app.recipes.train_recipe.load_network` (``vanet.load_network``).
"""

from __future__ import annotations

import hashlib
import io
import os
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import torch

from vanet.arms.virtual import VirtualPoint
from vanet.errors import CheckpointError
from vanet.networks.base import KinematicsNetwork

#: The checkpoint file of a training run directory.
FILE = "checkpoint.pt"
MAGIC = b"vanet-checkpoint 1\n"
#: What every checkpoint holds.
KEYS = ("kind", "config", "network", "optimizer", "scheduler", "iteration", "rng", "history")


def save_checkpoint(path: str | Path, payload: dict[str, Any]) -> None:
    """Write ``payload`` (with every key of :data:`KEYS`) to ``path`` atomically."""
    path = Path(path)
    buffer = io.BytesIO()
    torch.save(payload, buffer)
    body = buffer.getvalue()
    tmp = temporary(path)
    try:
        with open(tmp, "wb") as fh:
            fh.write(MAGIC + hashlib.sha256(body).hexdigest().encode() + b"\n" + body)
            fh.flush()
            os.fsync(fh.fileno())
        os.replace(tmp, path)
    except BaseException:  # e.g. the disk is full: the previous checkpoint stays, whole
        tmp.unlink(missing_ok=True)
        raise


def temporary(path: str | Path) -> Path:
    """The temporary file :func:`save_checkpoint` writes before renaming it to ``path``."""
    path = Path(path)
    return path.with_name(f".{path.name}.tmp")


def read_checkpoint(path: str | Path) -> dict[str, Any]:
    """The payload of the checkpoint at ``path``; CheckpointError if missing, corrupt or foreign."""
    path = Path(path)
    try:
        raw = path.read_bytes()
    except FileNotFoundError:
        raise CheckpointError(f"{path}: no checkpoint there") from None
    except OSError as exc:
        raise CheckpointError(f"{path}: cannot read ({exc.strerror})") from exc
    if not raw.startswith(MAGIC):
        raise CheckpointError(f"{path}: not a vanet checkpoint")
    start = len(MAGIC) + 65  # 64 hex digits and a newline
    digest, body = raw[len(MAGIC) : start - 1], raw[start:]
    if hashlib.sha256(body).hexdigest().encode() != digest:
        raise CheckpointError(
            f"{path}: corrupt checkpoint (checksum mismatch: truncated or modified)"
        )
    try:
        payload = torch.load(io.BytesIO(body), map_location="cpu", weights_only=True)
    except Exception as exc:  # noqa: BLE001 - whatever torch raises, the file is unusable
        raise CheckpointError(f"{path}: corrupt checkpoint ({type(exc).__name__})") from exc
    missing = [k for k in KEYS if not isinstance(payload, dict) or k not in payload]
    if missing:
        raise CheckpointError(f"{path}: not a training checkpoint (no {', '.join(missing)})")
    return payload


def verify(
    path: str | Path,
    net: KinematicsNetwork,
    trained_arm: Any,
    arm: Any = None,
    points: Sequence[VirtualPoint] | None = None,
    kind: str | None = None,
) -> None:
    """Refuse a checkpoint's network unless it is what the caller expects.

    Args:
        path: The checkpoint file (for the messages).
        net: Its network, rebuilt.
        trained_arm: The arm it was trained for.
        arm: If given, the arm the network must have been trained for: the same number of joints,
            task dimension and link lengths.
        points: If given, the virtual end-points it must hold, in this order.
        kind: If given, the registry name it must have (``recursive``, ...).

    Raises:
        CheckpointError: It does not match ``arm``/``points``/``kind``.
    """
    if kind is not None and net.kind != kind:
        raise CheckpointError(f"{path}: holds a {net.kind!r} network, not {kind!r}")
    if arm is not None:
        _check_arm(Path(path), trained_arm, arm)
    if points is not None and tuple(points) != net.points:
        raise CheckpointError(
            f"{path}: holds subsystems {_labels(net.points, net.n_joints)}, "
            f"not {_labels(points, net.n_joints)}"
        )


def _labels(points: Sequence[VirtualPoint], m: int) -> str:
    return "[" + ", ".join(p.label(m) for p in points) + "]"


def _check_arm(path: Path, trained, arm) -> None:
    """Refuse ``arm`` unless it has the trained arm's joints, task dimension and link lengths."""
    lengths = trained.lengths()
    same = (
        arm.n_joints == trained.n_joints
        and arm.task_dim == trained.task_dim
        and torch.allclose(arm.lengths().to(lengths), lengths, rtol=0.0, atol=1e-12)
    )
    if not same:
        had = ", ".join(f"{v:g}" for v in lengths.tolist())
        got = ", ".join(f"{v:g}" for v in arm.lengths().tolist())
        raise CheckpointError(
            f"{path}: trained for a {trained.n_joints}-link arm with l = {trained.task_dim} and "
            f"link lengths [{had}] m, not a {arm.n_joints}-link arm with l = {arm.task_dim} and "
            f"[{got}] m"
        )


__all__ = ["FILE", "KEYS", "read_checkpoint", "save_checkpoint", "temporary", "verify"]
