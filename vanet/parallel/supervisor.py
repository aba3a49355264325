"""The loopback spawner: N rank processes on 127.0.0.1, supervised so that none outlives it."""

from __future__ import annotations

import ctypes
import datetime
import multiprocessing as mp
import os
import pickle
import signal
import sys
import threading
import time
import traceback
from collections.abc import Callable, Sequence
from multiprocessing import connection
from typing import Any

import torch
import torch.distributed as dist
from tqdm import tqdm

from vanet.errors import ConfigError, ExchangeError, VanetError
from vanet.parallel.group import STARTUP, check_timeout
from vanet.uninterruptible import uninterruptible


def spawn(
    fn: Callable[..., Any], nproc: int, args: Sequence[Any] = (), timeout: float = 30.0
) -> list[Any]:
    """Run ``fn(*args)`` in ``nproc`` new processes on 127.0.0.1 and return their results.

    Each process gets torchrun's environment (``RANK``, ``WORLD_SIZE``, ``LOCAL_RANK``,
    ``LOCAL_WORLD_SIZE``, ``MASTER_ADDR=127.0.0.1``, ``MASTER_PORT``), gloo and nccl bound to
    the loopback interface, ``cpu_count // nproc`` threads, and dies with this process. ``fn``
    joins the group itself (:func:`process_group`); the group's store lives here, so it outlives
    any rank.

    A rank ends as soon as it has sent its outcome. When a rank fails, the others are given
    ``timeout`` (plus a margin) to end on their own (saving what they have); the ranks the
    survivors name as lost are killed as soon as every other rank has reported, and any still
    running after the margin are killed. No process outlives this call.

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
        ConfigError: ``nproc`` < 1, or ``timeout`` not a finite number > 0.
    """
    if nproc < 1:
        raise ConfigError(f"nproc: must be >= 1, got {nproc}")
    check_timeout(timeout)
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
            # a rank started is a rank killed below, however this process ends
            with uninterruptible():
                p.start()
                procs.append(p)
            send.close()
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
    # tqdm's default lock is a multiprocessing semaphore, which a killed rank would leave to the
    # resource tracker (a warning at the spawner's exit); a rank draws at most one bar.
    tqdm.set_lock(threading.RLock())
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
    # Done: end now. After a lost peer, tearing down torch's group objects at the interpreter's
    # exit takes seconds (measured ~3 s with a stalled peer), and the run's outcome is sent.
    sys.stdout.flush()
    sys.stderr.flush()
    os._exit(0 if out[0] == "ok" else 1)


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
        silent = [r for r in range(n) if r not in ended and r not in outcome]
        late = time.monotonic() >= deadline
        # Kill at once the ranks the survivors named lost, when no other rank is yet to report.
        doomed = [r for r in range(n) if r not in ended] if late else []
        if silent and set(silent) <= named:
            doomed = sorted(set(doomed) | set(silent))
        for r in doomed:
            procs[r].kill()
            procs[r].join()
            ended.add(r)
            killed.add(r)
    results = [outcome.get(r) for r in range(n)]
    if all(m is not None and m[0] == "ok" for m in results):
        return [m[1] for m in results if m is not None]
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
