"""Saving and loading subsystem networks: the kind, its constructor arguments and its weights.

A network is stored as a *record* -- its registry kind, the constructor arguments that rebuild it
(plain data: :meth:`~vanet.networks.base.KinematicsNetwork.arguments`) and its ``state_dict`` --
beside a description of the arm it was trained for (joints, task dimension, link lengths), so
that :func:`load_network` can refuse a network trained for another arm. Nothing of a config file
is needed to read one back: the registry kind and the arguments are the whole recipe.

A file is a header line, the SHA-256 of the payload and the payload written by ``torch.save``
(tensors, numbers, strings, lists only; read back with ``weights_only=True``). It is written to a
temporary file beside the target and renamed into place (``os.replace``), so an interruption
leaves either the previous file or the new one, never half of one. Reading refuses a file that is
truncated, modified or not vanet's, and one written by an earlier vanet, each in one line naming
the file. A training checkpoint (:mod:`vanet.training.checkpoint`) is the same file with the
optimiser's state beside the network's record: :func:`load_network` reads both.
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
from vanet.errors import ArgumentError, CheckpointError, ParameterError
from vanet.networks import NETWORKS
from vanet.networks.base import KinematicsNetwork

#: The first line of every file; format 1 stored the training config instead of the record.
MAGIC = b"vanet-checkpoint 2\n"
_EARLIER = b"vanet-checkpoint 1\n"


def network_record(network: KinematicsNetwork) -> dict[str, Any]:
    """The network as plain data: ``{"kind", "arguments", "state"}``.

    Raises:
        ParameterError: The network holds its arm (``exact``, ``spatial``): nothing to save.
    """
    try:
        arguments = network.arguments()
    except ArgumentError as exc:
        raise ParameterError(f"network: {exc.reason}") from exc
    return {"kind": network.kind, "arguments": arguments, "state": network.state_dict()}


def network_from_record(record: dict[str, Any]) -> KinematicsNetwork:
    """Rebuild the network of a :func:`network_record` (trainable, in train mode).

    Raises:
        ArgumentError: The record names an unknown kind or arguments its class refuses.
        RuntimeError: The state does not fit the rebuilt network (``load_state_dict``).
    """
    kind = record["kind"]
    if kind not in NETWORKS:
        raise ParameterError(f"kind: unknown network kind {kind!r}")
    args = dict(record["arguments"])
    args["points"] = [VirtualPoint(int(link), float(at)) for link, at in args["points"]]
    if "dtype" in args:
        args["dtype"] = getattr(torch, args["dtype"])
    network = NETWORKS[kind](**args)
    network.load_state_dict(record["state"])
    return network


def arm_record(arm: Any) -> dict[str, Any]:
    """What a network's file records of the arm it was trained for."""
    return {
        "n_joints": arm.n_joints,
        "task_dim": arm.task_dim,
        "lengths": arm.lengths().tolist(),
    }


def write_payload(path: str | Path, payload: dict[str, Any]) -> None:
    """Write ``payload`` (a dict with a ``network`` record) to ``path`` atomically."""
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
    except BaseException:  # e.g. the disk is full: the previous file stays, whole
        tmp.unlink(missing_ok=True)
        raise


def temporary(path: str | Path) -> Path:
    """The temporary file :func:`write_payload` writes before renaming it to ``path``."""
    path = Path(path)
    return path.with_name(f".{path.name}.tmp")


def read_payload(path: str | Path) -> dict[str, Any]:
    """The payload of the file at ``path``; CheckpointError if missing, corrupt or foreign."""
    path = Path(path)
    try:
        raw = path.read_bytes()
    except FileNotFoundError:
        raise CheckpointError(f"{path}: no checkpoint there") from None
    except OSError as exc:
        raise CheckpointError(f"{path}: cannot read ({exc.strerror})") from exc
    if raw.startswith(_EARLIER):
        raise CheckpointError(
            f"{path}: written by an earlier vanet (format 1, which stored the training config "
            "instead of the network): train the network again with this version"
        )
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
    if not isinstance(payload, dict) or not isinstance(payload.get("network"), dict):
        raise CheckpointError(f"{path}: not a vanet checkpoint (no network)")
    return payload


def save_network(network: KinematicsNetwork, path: str | Path, arm: Any = None) -> None:
    """Write ``network`` to ``path`` (atomically), for :func:`load_network`.

    Args:
        network: A trained network (``mlp``, ``cumulative`` or ``recursive``).
        path: The file to write (conventionally ``*.pt``).
        arm: The arm it was trained for: recorded so that :func:`load_network` with ``arm`` can
            refuse another arm's link lengths (without it, only the joints and the task
            dimension are checked).

    Raises:
        ParameterError: ``network`` holds its arm (``exact``, ``spatial``): nothing to save.
    """
    payload = {
        "network": network_record(network),
        "arm": None if arm is None else arm_record(arm),
    }
    write_payload(path, payload)


def load_network(
    path: str | Path,
    arm: Any = None,
    points: Sequence[VirtualPoint] | None = None,
    kind: str | None = None,
) -> KinematicsNetwork:
    """The network of a file written by :func:`save_network` or by training, frozen.

    Frozen: no gradients to its weights, eval mode; its inputs may require gradients (the
    generation mode's δ = -∂E/∂θ).

    Args:
        path: The file (a network file, or a training run's ``checkpoint.pt``).
        arm: If given, the arm the network must have been trained for: the same number of joints,
            task dimension and (where the file records them) link lengths.
        points: If given, the virtual end-points it must hold, in this order.
        kind: If given, the registry name it must have (``recursive``, ...).

    Raises:
        CheckpointError: The file is missing, corrupt, of an earlier vanet, or does not match
            ``arm``/``points``/``kind`` (one line naming the file).
    """
    payload = read_payload(path)
    try:
        network = network_from_record(payload["network"])
    except (ArgumentError, RuntimeError, KeyError, TypeError, ValueError) as exc:
        first = str(exc).strip().splitlines()[0] if str(exc).strip() else type(exc).__name__
        raise CheckpointError(f"{path}: cannot rebuild its network ({first})") from exc
    verify(path, network, payload.get("arm"), arm, points, kind)
    network.requires_grad_(False)
    return network.eval()


def verify(
    path: str | Path,
    network: KinematicsNetwork,
    trained: dict[str, Any] | None,
    arm: Any = None,
    points: Sequence[VirtualPoint] | None = None,
    kind: str | None = None,
) -> None:
    """Refuse a file's network unless it is what the caller expects.

    Args:
        path: The file (for the messages).
        network: Its network, rebuilt.
        trained: Its :func:`arm_record`, or None (not recorded).
        arm: If given, the arm the network must have been trained for.
        points: If given, the virtual end-points it must hold, in this order.
        kind: If given, the registry name it must have.

    Raises:
        CheckpointError: It does not match ``arm``/``points``/``kind``.
    """
    if kind is not None and network.kind != kind:
        raise CheckpointError(f"{path}: holds a {network.kind!r} network, not {kind!r}")
    if arm is not None:
        _check_arm(Path(path), network, trained, arm)
    if points is not None and tuple(points) != network.points:
        raise CheckpointError(
            f"{path}: holds subsystems {_labels(network.points, network.n_joints)}, "
            f"not {_labels(points, network.n_joints)}"
        )


def _labels(points: Sequence[VirtualPoint], m: int) -> str:
    return "[" + ", ".join(p.label(m) for p in points) + "]"


def _check_arm(path: Path, network: KinematicsNetwork, trained, arm) -> None:
    """Refuse ``arm`` unless it has the trained arm's joints, task dimension and link lengths."""
    if trained is None:
        if (arm.n_joints, arm.task_dim) != (network.n_joints, network.task_dim):
            raise CheckpointError(
                f"{path}: holds a network of a {network.n_joints}-link arm with l = "
                f"{network.task_dim}, not a {arm.n_joints}-link arm with l = {arm.task_dim}"
            )
        return
    lengths = torch.tensor(trained["lengths"], dtype=torch.float64)
    same = (
        arm.n_joints == trained["n_joints"]
        and arm.task_dim == trained["task_dim"]
        and torch.allclose(arm.lengths().to(lengths), lengths, rtol=0.0, atol=1e-12)
    )
    if not same:
        had = ", ".join(f"{v:g}" for v in lengths.tolist())
        got = ", ".join(f"{v:g}" for v in arm.lengths().tolist())
        raise CheckpointError(
            f"{path}: trained for a {trained['n_joints']}-link arm with l = "
            f"{trained['task_dim']} and link lengths [{had}] m, not a {arm.n_joints}-link arm "
            f"with l = {arm.task_dim} and [{got}] m"
        )


__all__ = [
    "MAGIC",
    "arm_record",
    "load_network",
    "network_from_record",
    "network_record",
    "read_payload",
    "save_network",
    "temporary",
    "verify",
    "write_payload",
]
