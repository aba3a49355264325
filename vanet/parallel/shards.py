"""Sharded goals: independent ranks, told apart from lost ones by heartbeats, and the merged batch.

Each rank solves a shard of the goals (:func:`~vanet.parallel.group.partition` of the batch)
in-process and exchanges nothing until the end; the shards are merged into one trajectory
(:func:`merge_batches`).
"""

from __future__ import annotations

import itertools
import threading
import time
from collections.abc import Sequence
from typing import Any

from vanet.errors import ExchangeError
from vanet.generation import Trajectory
from vanet.parallel.group import Group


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
            err.lost = tuple(lost)  # type: ignore[attr-defined]  # read by spawn()
            raise err
        time.sleep(0.05)


def merge_batches(parts: Sequence[Trajectory]) -> Trajectory:
    """The trajectories of consecutive shards of goals as one, equal to one in-process batch."""
    return Trajectory.cat(parts)
