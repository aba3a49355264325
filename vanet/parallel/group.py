"""Joining the process group: each process's rank, its device, and who owns which subsystems.

Ranks are started by :func:`~vanet.parallel.supervisor.spawn` (loopback only) or by
``torchrun``; either way :func:`process_group` joins them (gloo on CPU, nccl on CUDA) through the
store at ``MASTER_ADDR:MASTER_PORT``, which outlives any rank (the spawner's or torchrun's agent).
"""

from __future__ import annotations

import contextlib
import dataclasses
import datetime
import itertools
import math
import os
import re
import time
from collections.abc import Iterator, Sequence
from typing import Any

import torch
import torch.distributed as dist

from vanet.errors import ConfigError, ExchangeError, VanetError

#: How long a rank waits for the others to join the group (start-up, network building) [s].
STARTUP = 120.0
#: Numbers of the groups of this process (the same sequence on every rank).
_GROUPS = itertools.count()


def partition(n: int, parts: int, what: str = "items") -> tuple[range, ...]:
    """Split items 0 .. n-1 into ``parts`` contiguous blocks whose sizes differ by at most one.

    The first ``n % parts`` blocks hold one item more. Used for subsystems (each rank owns a
    block) and for goals (each rank solves a shard).

    Args:
        n: Number of items.
        parts: Number of blocks (ranks).
        what: What the items are, for the message (``subsystems``, ``goals``).

    Raises:
        ConfigError: ``parts`` < 1 or more parts than items.
    """
    if parts < 1:
        raise ConfigError(f"nproc: must be >= 1, got {parts}")
    if parts > n:
        raise ConfigError(
            f"nproc: cannot split {n} {what} among {parts} processes (at most {n}, one {what[:-1]} "
            "or more each)"
        )
    size, extra = divmod(n, parts)
    bounds = [0]
    for r in range(parts):
        bounds.append(bounds[-1] + size + (r < extra))
    return tuple(range(a, b) for a, b in zip(bounds[:-1], bounds[1:]))


def describe_block(block: range, labels: Sequence[str] | None = None) -> str:
    """``subsystems 5-7 (joint 4, link 4 @ 0.50, end-effector)``: 1-based, as the paper's k."""
    first, last = block.start + 1, block.stop
    span = f"subsystem {first}" if first == last else f"subsystems {first}-{last}"
    if labels is None:
        return span
    return f"{span} ({', '.join(labels[k] for k in block)})"


@dataclasses.dataclass(frozen=True)
class Rank:
    """A process's place in the group (from torchrun's or :func:`spawn`'s environment).

    Attributes:
        rank: Global rank, 0 .. world - 1.
        world: Number of ranks.
        local_rank: Rank on this machine (selects the GPU).
        local_world: Ranks on this machine.
    """

    rank: int = 0
    world: int = 1
    local_rank: int = 0
    local_world: int = 1

    @classmethod
    def from_env(cls) -> Rank:
        """Read ``RANK``, ``WORLD_SIZE``, ``LOCAL_RANK``, ``LOCAL_WORLD_SIZE`` (defaults: alone)."""
        env = os.environ
        world = int(env.get("WORLD_SIZE", "1"))
        return cls(
            rank=int(env.get("RANK", "0")),
            world=world,
            local_rank=int(env.get("LOCAL_RANK", "0")),
            local_world=int(env.get("LOCAL_WORLD_SIZE", str(world))),
        )

    @staticmethod
    def launched() -> bool:
        """Whether this process is one rank of several (torchrun or :func:`spawn` set the env)."""
        return Rank.from_env().world > 1 and "MASTER_PORT" in os.environ

    def device(self, want: str | None = None) -> torch.device:
        """The device this rank computes on.

        Args:
            want: ``cpu``, ``cuda`` or None (auto: ``cuda:<local_rank>`` when every local rank
                has a GPU of its own, since nccl allows one rank per GPU; else ``cpu``).
        """
        enough = torch.cuda.is_available() and torch.cuda.device_count() >= self.local_world
        if want == "cuda" and not enough:
            raise VanetError(
                f"device: cuda needs one GPU per rank, {self.local_world} ranks but "
                f"{torch.cuda.device_count() if torch.cuda.is_available() else 0} GPUs"
            )
        if want == "cuda" or (want is None and enough):
            return torch.device("cuda", self.local_rank)
        return torch.device("cpu")


@dataclasses.dataclass(frozen=True)
class Group:
    """A joined process group.

    Attributes:
        me: This rank.
        device: Where this rank computes (nccl: its GPU; gloo: the CPU).
        backend: ``gloo`` or ``nccl``.
        store: The group's key-value store (roll call, heartbeats).
        timeout: T [s]: collectives wait T/2, the roll call another T/2.
    """

    me: Rank
    device: torch.device
    backend: str
    store: Any
    timeout: float


#: The shortest group timeout T [s]. A collective waits T/2: below half a second, a process that
#: a loaded machine leaves unscheduled for a moment would be taken for lost (gloo's waits are
#: whole milliseconds: T = 0.001 s waited 0 ms and failed every run).
MIN_TIMEOUT = 1.0


def check_timeout(timeout: float) -> float:
    """``timeout`` [s] if it is a finite number >= :data:`MIN_TIMEOUT` that torch's timeouts hold.

    Raises:
        ConfigError: Below :data:`MIN_TIMEOUT`, not finite, or too large for a ``timedelta``.
    """
    if not MIN_TIMEOUT <= timeout < math.inf:
        raise ConfigError(
            f"timeout: must be a finite number of seconds >= {MIN_TIMEOUT:g}, got {timeout}"
        )
    try:
        datetime.timedelta(seconds=max(STARTUP, timeout))
    except OverflowError:
        raise ConfigError(f"timeout: {timeout:g} s is too large") from None
    return timeout


def roll_call(store: Any, name: str, rank: int, world: int, wait: float) -> list[int] | None:
    """Report in under ``name`` and return the ranks that did not report within ``wait`` [s].

    Returns:
        The missing ranks (empty if all reported), or None if the store cannot be reached.
    """
    keys = [f"{name}/{r}" for r in range(world)]
    deadline = time.monotonic() + wait
    try:
        store.set(keys[rank], "here")
        while True:
            present = [store.check([k]) for k in keys]
            if all(present) or time.monotonic() >= deadline:
                return [r for r, ok in enumerate(present) if not ok]
            time.sleep(0.05)
    except RuntimeError:
        return None


def gather(store: Any, name: str, me: Rank, wait: float, doing: str) -> None:
    """Wait until every rank has reached ``name`` (a barrier in the store), at most ``wait`` [s].

    Args:
        store: The group's store.
        name: The barrier's key prefix (unique in the group).
        me: This rank.
        wait: How long to wait for the others [s].
        doing: What the ranks finish before the barrier, for the message (``joining``).

    Raises:
        ExchangeError: A rank did not arrive within ``wait`` (or the store is unreachable).
    """
    missing = roll_call(store, name, me.rank, me.world, wait)
    if missing is None:
        raise ExchangeError(f"rank {me.rank}: the group's store is unreachable while {doing}")
    if missing:
        ranks = (
            "ranks " + ", ".join(map(str, missing)) if len(missing) > 1 else f"rank {missing[0]}"
        )
        err = ExchangeError(f"lost {ranks}: not done {doing} within {wait:g} s")
        err.lost = tuple(missing)  # type: ignore[attr-defined]  # read by spawn()
        raise err


@contextlib.contextmanager
def process_group(timeout: float = 30.0, device: str | None = None) -> Iterator[Group]:
    """Join the group of this process's rank, and leave it at the end of the block.

    The store at ``MASTER_ADDR:MASTER_PORT`` is joined as a client: :func:`spawn` and torchrun's
    agent host it outside the ranks, so it outlives a lost rank and the roll call can use it.

    The ranks first wait up to :data:`STARTUP` for each other in the store (starting a process
    that imports torch can take longer than T/2 on a loaded machine); then gloo or nccl connects
    them, and from then on a collective waits T/2.

    Args:
        timeout: T [s]; a collective waits T/2 for the other ranks.
        device: ``cpu``, ``cuda`` or None (auto, see :meth:`Rank.device`).

    Raises:
        ConfigError: ``timeout`` is not a finite number > 0.
        ExchangeError: The store is unreachable, or a rank did not join within :data:`STARTUP`.
    """
    check_timeout(timeout)
    me = Rank.from_env()
    dev = me.device(device)
    backend = "nccl" if dev.type == "cuda" else "gloo"
    startup = datetime.timedelta(seconds=max(STARTUP, timeout))
    try:
        store = dist.TCPStore(
            os.environ["MASTER_ADDR"],
            int(os.environ["MASTER_PORT"]),
            is_master=False,
            timeout=startup,
        )
    except KeyError as exc:
        raise VanetError(f"not launched as a rank: {exc.args[0]} is not set") from None
    except RuntimeError as exc:
        raise ExchangeError(
            f"rank {me.rank}: cannot reach the group's store ({_reason(exc)})"
        ) from exc
    if dev.type == "cuda":
        torch.cuda.set_device(dev)
    number = next(_GROUPS)  # keys of earlier groups of this run stay apart
    ours = dist.PrefixStore(f"vanet{number}", store)
    gather(ours, "joined", me, startup.total_seconds(), "joining the group")
    dist.init_process_group(
        backend,
        store=dist.PrefixStore(f"pg{number}", store),
        rank=me.rank,
        world_size=me.world,
        timeout=datetime.timedelta(seconds=timeout / 2),
    )
    try:
        yield Group(me, dev, backend, ours, timeout)
    finally:
        dist.destroy_process_group()


def _reason(exc: BaseException) -> str:
    """The first sentence of a c10d/gloo error, without its source location."""
    line = str(exc).strip().splitlines()[0] if str(exc).strip() else type(exc).__name__
    line = re.sub(r"^\[[^\]]*\]\s*", "", line)
    return line.split(". ")[0].rstrip(".")
