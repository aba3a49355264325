"""Parallel and distributed subsystems on ``torch.distributed`` (Fig. 4(a), Sec. III-B).

"The joint angle of the actual arm ... can be computed through exchanging the steepest descent
direction δ^k of the error function among subsystems" (Sec. III-B). Here the subsystems live in
several processes (*ranks*): rank r owns a contiguous block of subsystems (:func:`partition`),
builds only their networks (:meth:`~vanet.networks.base.KinematicsNetwork.select`) and keeps its
own copy of u, θ = ḡ(u) and its subsystems' λ^k. The ranks all-reduce their partial sums
(Σ λ^k δ^k, Σ δ^k, Σ E^k, Σ λ^k E^k, Σ λ^k J^kᵀW^kJ^k) and per-subsystem records in one round per
flow evaluation (:class:`DistributedExchange`), so every copy follows the same law with the same
bits and the copies stay identical, as the analysis of Sec. III-B assumes (θ^1 = ... = θ^n).

A second kind of parallelism shards many independent goals across ranks (:func:`partition` of
the batch); each rank solves its shard in-process and the shards are merged into one trajectory
(:func:`merge_batches`).

Ranks are started by :func:`spawn` (loopback only: ``vanet generate CONFIG --nproc N``) or by
``torchrun``; either way :func:`process_group` joins them (gloo on CPU, nccl on CUDA) through the
store at ``MASTER_ADDR:MASTER_PORT``, which outlives any rank (the spawner's or torchrun's agent).
:func:`generate` is one rank's share of a run.

Faults. With ``timeout`` T, a collective waits T/2 for the other ranks; a rank that sees it fail
(a peer died: at once; a peer stalled: after T/2) calls the roll: every surviving rank reports in
the store, and whoever has not reported within another T/2 is lost. The survivors raise
:class:`~vanet.errors.ExchangeError` naming the lost ranks' subsystems, so a dead or stalled rank
ends the others within T, and the lowest survivor saves the trajectory so far; :func:`spawn`
then kills what is left, so no process outlives it. See ``docs/parallel.md``.
"""

from __future__ import annotations

import contextlib
import ctypes
import dataclasses
import datetime
import itertools
import multiprocessing as mp
import os
import pickle
import re
import signal
import sys
import threading
import time
import traceback
from collections.abc import Callable, Iterator, Sequence
from multiprocessing import connection
from pathlib import Path
from typing import Any

import torch
import torch.distributed as dist

from vanet.errors import ExchangeError, VanetError
from vanet.exchange import Exchange
from vanet.generation import Generator, Trajectory
from vanet.io import save_npz

#: How long a rank waits for the others to join the group (start-up, network building) [s].
STARTUP = 120.0
#: Numbers of the groups and roll calls of this process (the same sequence on every rank).
_GROUPS = itertools.count()
_ROLLS = itertools.count()

# ----------------------------------------------------------------------------------------------
# Who owns what


def partition(n: int, parts: int) -> tuple[range, ...]:
    """Split items 0 .. n-1 into ``parts`` contiguous blocks whose sizes differ by at most one.

    The first ``n % parts`` blocks hold one item more. Used for subsystems (each rank owns a
    block) and for goals (each rank solves a shard).

    Raises:
        ValueError: ``parts`` < 1 or more parts than items.
    """
    if parts < 1:
        raise ValueError(f"parts: must be >= 1, got {parts}")
    if parts > n:
        raise ValueError(f"cannot split {n} items into {parts} non-empty parts")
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


# ----------------------------------------------------------------------------------------------
# Joining the process group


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
        return int(os.environ.get("WORLD_SIZE", "1")) > 1 and "MASTER_PORT" in os.environ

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


@contextlib.contextmanager
def process_group(timeout: float = 30.0, device: str | None = None) -> Iterator[Group]:
    """Join the group of this process's rank, and leave it at the end of the block.

    The store at ``MASTER_ADDR:MASTER_PORT`` is joined as a client: :func:`spawn` and torchrun's
    agent host it outside the ranks, so it outlives a lost rank and the roll call can use it.

    Args:
        timeout: T [s]; a collective waits T/2 for the other ranks.
        device: ``cpu``, ``cuda`` or None (auto, see :meth:`Rank.device`).
    """
    if not timeout > 0:
        raise VanetError(f"timeout: must be > 0 s, got {timeout}")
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
    dist.init_process_group(
        backend,
        store=dist.PrefixStore(f"pg{number}", store),
        rank=me.rank,
        world_size=me.world,
        timeout=datetime.timedelta(seconds=timeout / 2),
    )
    try:
        yield Group(me, dev, backend, dist.PrefixStore(f"vanet{number}", store), timeout)
    finally:
        dist.destroy_process_group()


def _reason(exc: BaseException) -> str:
    """The first sentence of a c10d/gloo error, without its source location."""
    line = str(exc).strip().splitlines()[0] if str(exc).strip() else type(exc).__name__
    line = re.sub(r"^\[[^\]]*\]\s*", "", line)
    return line.split(". ")[0].rstrip(".")


# ----------------------------------------------------------------------------------------------
# The exchange


class DistributedExchange(Exchange):
    """Holders in several ranks: one all-reduce per round of sums and records.

    The contract of :class:`~vanet.exchange.InProcessExchange` across processes. A round
    (:meth:`sum_and_gather`) all-reduces one flat buffer: this rank's sum over its holders, and
    each record placed in a zero-filled (B, n, ...) tensor at this rank's subsystems. Every rank
    fills only its own subsystems, so the all-reduce adds each record to zeros and the records
    arrive exactly; every rank gets the same bits, so the copies of θ, u and Λ stay identical.

    Args:
        group: The joined group.
        owners: The subsystems each rank holds, in rank order, contiguous and covering 0 .. n-1
            (:func:`partition`).
        labels: A name per subsystem for error messages (``VirtualPoint.label``).

    Attributes:
        seconds: Time spent in collectives so far [s] (the exchange's share of a step).
        calls: Collectives so far.
    """

    def __init__(self, group: Group, owners: Sequence[range], labels: Sequence[str] | None = None):
        self.group = group
        self.owners = tuple(owners)
        if len(self.owners) != group.me.world:
            raise ValueError(f"{len(self.owners)} blocks of subsystems for {group.me.world} ranks")
        self.n = self.owners[-1].stop
        self.labels = labels
        self.seconds = 0.0
        self.calls = 0
        self._roll = f"roll{next(_ROLLS)}"

    @property
    def mine(self) -> range:
        """The subsystems this rank holds."""
        return self.owners[self.group.me.rank]

    def layout(self, local: int) -> tuple[int, int]:
        """(n, first) of this rank's block; ``local`` must be its size."""
        if local != len(self.mine):
            raise ValueError(
                f"rank {self.group.me.rank} holds {len(self.mine)} subsystems, not {local}"
            )
        return self.n, self.mine.start

    def sum(self, partials: Sequence[torch.Tensor]) -> torch.Tensor:
        """Σ over this rank's holders, all-reduced over the ranks: ``[(B, c)] -> (B, c)``."""
        return self._round(partials, ())[0]

    def gather(self, parts: Sequence[torch.Tensor]) -> torch.Tensor:
        """Every rank's ``(B, n_r, ...)`` values, in subsystem order: ``(B, n, ...)``."""
        return self._round(None, (parts,))[0]

    def gather_many(self, *parts: Sequence[torch.Tensor]) -> tuple[torch.Tensor, ...]:
        """:meth:`gather` of each argument in one all-reduce."""
        return self._round(None, parts)

    def sum_and_gather(
        self, partials: Sequence[torch.Tensor], *parts: Sequence[torch.Tensor]
    ) -> tuple[torch.Tensor, ...]:
        """:meth:`sum` and :meth:`gather` of each of ``parts`` in one all-reduce."""
        return self._round(partials, parts)

    def _round(self, partials, parts) -> tuple[torch.Tensor, ...]:
        local = [p[0] if len(p) == 1 else torch.cat(list(p), dim=1) for p in parts]
        pieces = []
        if partials is not None:
            total = partials[0]
            for p in partials[1:]:
                total = total + p
            pieces.append(total)
        first, last = self.mine.start, self.mine.stop
        for rec in local:
            if rec.shape[1] != last - first:
                raise ValueError(f"rank holds {last - first} subsystems, got {rec.shape[1]}")
            full = rec.new_zeros((rec.shape[0], self.n, *rec.shape[2:]))
            full[:, first:last] = rec
            pieces.append(full)
        dtype = pieces[0].dtype if pieces[0].is_floating_point() else torch.float64
        flat = torch.cat([p.reshape(-1).to(dtype) for p in pieces])
        self._collective(dist.all_reduce, flat)
        out, at = [], 0
        for p in pieces:
            out.append(flat[at : at + p.numel()].view(p.shape).to(p.dtype))
            at += p.numel()
        return tuple(out)

    def _collective(self, op: Callable[..., Any], *args: Any) -> None:
        start = time.perf_counter()
        try:
            op(*args)
        except RuntimeError as exc:  # gloo/nccl: a peer closed its connection or timed out
            raise self._lost(exc) from exc
        finally:
            self.seconds += time.perf_counter() - start
            self.calls += 1

    def _lost(self, exc: RuntimeError) -> ExchangeError:
        """The roll call after a failed collective: who did not report within T/2."""
        g = self.group
        wait = g.timeout / 2
        lost = roll_call(g.store, self._roll, g.me.rank, g.me.world, wait)
        reason = _reason(exc)
        if lost is None:
            return ExchangeError(
                f"rank {g.me.rank}: the exchange failed ({reason}) and the store is unreachable"
            )
        if not lost:
            return ExchangeError(f"the exchange failed on every rank ({reason})")
        who = "; ".join(f"rank {r} ({describe_block(self.owners[r], self.labels)})" for r in lost)
        err = ExchangeError(f"lost {who}: no answer within {wait:g} s ({reason})")
        err.lost = tuple(lost)  # type: ignore[attr-defined] - read by spawn()
        return err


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


# ----------------------------------------------------------------------------------------------
# Independent ranks (sharded goals): heartbeats instead of lock-step collectives


class Heartbeat:
    """A thread that counts up ``beat/<rank>`` in the store every ``period`` s.

    Ranks that solve independent shards exchange nothing until the end, so a rank that waits for
    the others tells a live one (still working) from a lost one (no beat) by its heartbeat. The
    count, not a clock, is stored, so the ranks' clocks need not agree.
    """

    def __init__(self, store: Any, rank: int, period: float):
        self.store, self.key, self.period = store, f"beat/{rank}", period
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._beat, name="vanet-heartbeat", daemon=True)

    def _beat(self) -> None:
        for n in itertools.count():
            try:
                self.store.set(self.key, str(n))
            except RuntimeError:  # the store is gone: the group is ending
                return
            if self._stop.wait(self.period):
                return

    def __enter__(self) -> Heartbeat:
        self._thread.start()
        return self

    def __exit__(self, *exc: object) -> None:
        self._stop.set()
        self._thread.join()


def wait_for_all(group: Group, name: str, blocks: Sequence[range], what: str = "goals") -> None:
    """Say this rank is done with ``name``; wait until all are, or one stops beating for T/2.

    Args:
        group: The joined group (every rank inside a :class:`Heartbeat`).
        name: What the ranks finish (a store key prefix).
        blocks: Each rank's items, for the error message.
        what: What the items are (``goals``).

    Raises:
        ExchangeError: A rank that is not done has not beaten for T/2 s.
    """
    store, me, wait = group.store, group.me, group.timeout / 2
    store.set(f"{name}/{me.rank}", "done")
    seen: dict[int, tuple[str, float]] = {}  # rank -> (last beat, when it changed)
    while True:
        pending = [r for r in range(me.world) if not store.check([f"{name}/{r}"])]
        if not pending:
            return
        now = time.monotonic()
        lost = []
        for r in pending:
            beat = store.get(f"beat/{r}").decode() if store.check([f"beat/{r}"]) else ""
            if r not in seen or seen[r][0] != beat:
                seen[r] = (beat, now)
            elif now - seen[r][1] > wait:
                lost.append(r)
        if lost:
            who = "; ".join(
                f"rank {r} ({what} {blocks[r].start + 1}-{blocks[r].stop})" for r in lost
            )
            err = ExchangeError(f"lost {who}: no heartbeat for {wait:g} s")
            err.lost = tuple(lost)  # type: ignore[attr-defined] - read by spawn()
            raise err
        time.sleep(0.05)


# ----------------------------------------------------------------------------------------------
# Loopback spawner


def spawn(
    fn: Callable[..., Any], nproc: int, args: Sequence[Any] = (), timeout: float = 30.0
) -> list[Any]:
    """Run ``fn(*args)`` in ``nproc`` new processes on 127.0.0.1 and return their results.

    Each process gets torchrun's environment (``RANK``, ``WORLD_SIZE``, ``LOCAL_RANK``,
    ``LOCAL_WORLD_SIZE``, ``MASTER_ADDR=127.0.0.1``, ``MASTER_PORT``), gloo and nccl bound to
    the loopback interface, ``cpu_count // nproc`` threads, and dies with this process. ``fn``
    joins the group itself (:func:`process_group`); the group's store lives here, so it outlives
    any rank.

    When a rank fails, the others are given ``timeout`` (plus a margin) to end on their own
    (saving what they have); ranks the survivors name as lost, and any still running after
    that, are killed. No process outlives this call.

    Args:
        fn: A picklable function (module level), called in every rank.
        nproc: Number of ranks.
        args: Its arguments (picklable).
        timeout: T [s] of the group.

    Returns:
        Each rank's return value, in rank order.

    Raises:
        ExchangeError: A rank was lost (the survivors' message, with how each lost rank ended).
        VanetError: The ranks failed with a user error (bad config, ...).
        RuntimeError: A rank crashed (its traceback is on stderr).
    """
    if nproc < 1:
        raise ValueError(f"nproc: must be >= 1, got {nproc}")
    store = dist.TCPStore(
        "127.0.0.1",
        0,
        None,
        is_master=True,
        wait_for_workers=False,
        timeout=datetime.timedelta(seconds=max(STARTUP, timeout)),
    )
    ctx = mp.get_context("spawn")
    threads = max(1, (os.cpu_count() or 1) // nproc)
    procs, pipes = [], []
    try:
        for r in range(nproc):
            recv, send = ctx.Pipe(duplex=False)
            env = {
                "MASTER_ADDR": "127.0.0.1",
                "MASTER_PORT": str(store.port),
                "RANK": str(r),
                "WORLD_SIZE": str(nproc),
                "LOCAL_RANK": str(r),
                "LOCAL_WORLD_SIZE": str(nproc),
            }
            p = ctx.Process(
                target=_child,
                args=(env, threads, os.getpid(), fn, tuple(args), send),
                name=f"vanet-rank{r}",
                daemon=True,
            )
            p.start()
            send.close()
            procs.append(p)
            pipes.append(recv)
        return _supervise(procs, pipes, timeout)
    finally:
        for p in procs:
            if p.is_alive():
                p.kill()
        for p in procs:
            p.join()
        for c in pipes:
            c.close()
        del store


#: The loopback interface, for gloo and nccl.
_LOOPBACK = {"linux": "lo", "darwin": "lo0"}.get(sys.platform)


def _child(env: dict[str, str], threads: int, parent: int, fn, args, pipe) -> None:
    """A spawned rank: torchrun's environment, then ``fn(*args)``; the outcome goes up ``pipe``."""
    _die_with_parent(parent)
    os.environ.update(env)
    if _LOOPBACK:  # the spawner's group never leaves this machine
        os.environ["GLOO_SOCKET_IFNAME"] = os.environ["NCCL_SOCKET_IFNAME"] = _LOOPBACK
    torch.set_num_threads(threads)
    try:
        out: tuple = ("ok", fn(*args))
    except ExchangeError as exc:
        out = ("exchange", str(exc), getattr(exc, "lost", ()))
    except VanetError as exc:
        out = ("vanet", str(exc))
    except BaseException as exc:  # noqa: BLE001 - report any crash to the spawner
        traceback.print_exc()
        out = ("crash", f"{type(exc).__name__}: {exc}")
    # Plain pickle: tensors by value (torch's multiprocessing pickler would pass shared-memory
    # handles, which die with this process).
    pipe.send_bytes(pickle.dumps(out))
    pipe.close()


def _die_with_parent(parent: int) -> None:
    """Ask Linux to SIGKILL this process when the spawner dies (no orphan ranks)."""
    if sys.platform.startswith("linux"):
        ctypes.CDLL(None).prctl(1, signal.SIGKILL)  # PR_SET_PDEATHSIG
    if os.getppid() != parent:  # the spawner died before prctl
        os._exit(1)


def _supervise(procs: list, pipes: list, timeout: float) -> list[Any]:
    """Collect every rank's outcome; after a failure, give the rest ``timeout`` to end."""
    n = len(procs)
    outcome: dict[int, tuple | None] = {}  # rank -> message (None: ended without one)
    ended: set[int] = set()
    killed: set[int] = set()
    deadline = None
    while len(ended) < n:
        waiting = {pipes[r]: r for r in range(n) if r not in outcome}
        waiting.update({procs[r].sentinel: r for r in range(n) if r not in ended})
        left = None if deadline is None else max(0.0, deadline - time.monotonic())
        for obj in connection.wait(list(waiting), left):
            r = waiting[obj]
            if obj is procs[r].sentinel:
                procs[r].join()
                ended.add(r)
            if r not in outcome and (obj is pipes[r] or pipes[r].poll()):
                try:
                    outcome[r] = pickle.loads(pipes[r].recv_bytes())
                except EOFError:
                    outcome[r] = None
        failed = [r for r in range(n) if r in ended and (outcome.get(r) or ("",))[0] != "ok"]
        failed += [r for r, m in outcome.items() if m is not None and m[0] != "ok"]
        if not failed:
            continue
        if deadline is None:
            deadline = time.monotonic() + timeout + 5.0
        named = {q for m in outcome.values() if m and m[0] == "exchange" for q in m[2]}
        rest = [r for r in range(n) if r not in ended]
        if time.monotonic() >= deadline or (rest and set(rest) <= named):
            for r in rest:
                procs[r].kill()
                procs[r].join()
                ended.add(r)
                killed.add(r)
    if all(outcome.get(r) and outcome[r][0] == "ok" for r in range(n)):
        return [outcome[r][1] for r in range(n)]
    raise _failure(procs, outcome, killed)


def _failure(procs: list, outcome: dict[int, tuple | None], killed: set[int]) -> Exception:
    """One error from the ranks' outcomes: the survivors' message and how the others ended."""
    notes = []
    for r, p in enumerate(procs):
        m = outcome.get(r)
        if r in killed:
            notes.append(f"rank {r} did not end and was killed")
        elif m is None and p.exitcode is not None and p.exitcode < 0:
            notes.append(f"rank {r} was killed by {signal.Signals(-p.exitcode).name}")
        elif m is None:
            notes.append(f"rank {r} exited with status {p.exitcode}")
        elif m[0] == "crash":
            notes.append(f"rank {r} crashed: {m[1]}")
    tail = f" [{'; '.join(notes)}]" if notes else ""
    reported = [m for _, m in sorted(outcome.items()) if m is not None and m[0] != "ok"]
    for kind, cls in (("exchange", ExchangeError), ("vanet", VanetError)):
        first = next((m for m in reported if m[0] == kind), None)
        if first is not None:
            return cls(first[1] + tail)
    if any(m[0] == "crash" for m in reported):
        return RuntimeError("a rank crashed (its traceback is above)" + tail)
    return ExchangeError("a rank ended without a result" + tail)


# ----------------------------------------------------------------------------------------------
# One rank of a generation run


#: How work is split across ranks.
SPLITS = ("subsystems", "goals")

#: ``build(*args, subsystems=..., goals=..., exchange=...) -> (Generator, θ(0) (B, m))``.
Build = Callable[..., tuple[Generator, torch.Tensor]]


@dataclasses.dataclass(frozen=True)
class RankResult:
    """What a rank of :func:`generate` reports.

    Attributes:
        trajectory: The whole run's trajectory (every rank's copy with ``subsystems``; rank 0's
            merged batch with ``goals``, None on the other ranks).
        rank: The rank.
        subsystems: The subsystems (0-based) this rank computes.
        held: The labels of the virtual end-points whose networks this rank holds.
        goals: The batch elements this rank solved.
        parameters: Number of network parameters this rank holds.
        seconds: Wall time of the generation on this rank [s].
        exchange_seconds: Of which in collectives [s] (waiting for the others included).
        exchange_calls: Collectives.
    """

    trajectory: Trajectory | None
    rank: int
    subsystems: tuple[int, ...]
    held: tuple[str, ...]
    goals: range
    parameters: int
    seconds: float
    exchange_seconds: float
    exchange_calls: int


def generate(
    build: Build,
    args: Sequence[Any],
    labels: Sequence[str],
    batch: int,
    split: str = "subsystems",
    timeout: float = 30.0,
    partial: str | os.PathLike | None = None,
    progress: bool = False,
    device: str | None = None,
) -> RankResult:
    """Run this process's share of a generation (in a rank of :func:`spawn` or torchrun).

    ``subsystems``: rank r builds only the subsystems of block r of :func:`partition` (``build``
    selects them from the network) and exchanges sums with the other ranks every step; each
    rank keeps its own copy of θ, u and Λ. ``goals``: rank r solves shard r of the batch
    in-process; the shards are merged on rank 0.

    Args:
        build: Builds the generator of the given subsystems and goals (module level, picklable).
        args: Its positional arguments (e.g. the resolved config).
        labels: A name per subsystem (n = len(labels)), for messages.
        batch: B, the number of batch elements of the whole run.
        split: ``subsystems`` or ``goals``.
        timeout: T [s]: a lost rank ends the others within T.
        partial: Directory where the lowest surviving rank saves the trajectory up to a loss
            (``trajectory.npz``), or None.
        progress: Show a progress bar on rank 0.
        device: ``cpu``, ``cuda`` or None (auto).

    Raises:
        ExchangeError: A rank was lost; the message names its subsystems (or goals) and, with
            ``partial``, where the partial trajectory is.
    """
    if split not in SPLITS:
        raise VanetError(f"split: must be one of {', '.join(SPLITS)}, got {split!r}")
    me = Rank.from_env()
    n = len(labels)
    blocks = partition(n if split == "subsystems" else batch, me.world)
    mine = blocks[me.rank]
    show = progress and me.rank == 0
    with process_group(timeout, device) as group:
        start = time.perf_counter()
        if split == "subsystems":
            exchange: DistributedExchange | None = DistributedExchange(group, blocks, labels)
            gen, theta0 = build(*args, subsystems=mine, exchange=exchange)
            _to_device(gen, group.device)
            try:
                traj = gen.run(theta0.to(group.device), progress=show)
            except ExchangeError as exc:
                traj = getattr(exc, "partial", None)  # set by Generator.run
                raise _saved(exc, traj, partial, me.rank, "trajectory") from None
        else:
            exchange = None
            with Heartbeat(group.store, me.rank, min(1.0, timeout / 8)):
                gen, theta0 = build(*args, goals=mine)
                _to_device(gen, group.device)
                traj = gen.run(theta0.to(group.device), progress=show)
                try:
                    wait_for_all(group, "shards", blocks)
                except ExchangeError as exc:
                    name = f"goals{mine.start + 1}-{mine.stop}"
                    raise _saved(exc, traj, partial, me.rank, name) from None
        seconds = time.perf_counter() - start
        if split == "goals":
            shards = [None] * me.world if me.rank == 0 else None
            dist.gather_object(_to_cpu(traj), shards, dst=0)
            traj = merge_batches(shards) if shards is not None else None
    return RankResult(
        trajectory=_to_cpu(traj) if traj is not None else None,
        rank=me.rank,
        subsystems=tuple(mine) if split == "subsystems" else tuple(range(n)),
        held=tuple(p.label(g.network.n_joints) for g in gen.groups for p in g.network.points),
        goals=mine if split == "goals" else range(batch),
        parameters=sum(p.numel() for g in gen.groups for p in g.network.parameters()),
        seconds=seconds,
        exchange_seconds=exchange.seconds if exchange else 0.0,
        exchange_calls=exchange.calls if exchange else 0,
    )


def _saved(
    exc: ExchangeError, traj: Trajectory | None, where, rank: int, name: str
) -> ExchangeError:
    """``exc`` with where its partial trajectory went, saved by the lowest surviving rank.

    With ``subsystems`` every survivor holds the same trajectory (all subsystems, up to the last
    complete exchange), so one writes it; with ``goals`` each survivor writes its own shard.
    """
    lost = getattr(exc, "lost", ())
    first_alive = next(r for r in itertools.count() if r not in lost)
    writes = name != "trajectory" or rank == first_alive
    if traj is None or where is None or not writes:
        return exc
    path = Path(where) / f"{name}.npz"
    path.parent.mkdir(parents=True, exist_ok=True)
    save_npz(path, traj.arrays(), meta={"error": str(exc), "saved_by_rank": rank})
    steps = int(traj.steps.max())
    err = ExchangeError(f"{exc}; partial trajectory ({steps} steps) saved to {path}")
    err.lost = lost  # type: ignore[attr-defined] - read by spawn()
    return err


def _to_device(gen: Generator, device: torch.device) -> None:
    for g in gen.groups:
        g.network.to(device)


def _to_cpu(traj: Trajectory) -> Trajectory:
    """A copy with every tensor on the CPU (to send it to another process)."""
    return traj.to("cpu")


# ----------------------------------------------------------------------------------------------
# Sharded goals


def merge_batches(parts: Sequence[Trajectory]) -> Trajectory:
    """The trajectories of consecutive shards of goals as one, equal to one in-process batch."""
    return Trajectory.cat(parts)
