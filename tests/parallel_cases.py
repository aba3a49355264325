"""A rank that dies or stalls mid-run, for the fault tests of test_parallel.

Not a test module: the ranks that :func:`vanet.parallel.spawn` starts import it by name (and so
does the fresh interpreter of the SIGSTOP case), so test modules never import one another.
"""

from __future__ import annotations

import os
import signal
import time
from pathlib import Path

import torch
from conftest import CONFIGS

from vanet import parallel
from vanet.app.config import load_config
from vanet.app.recipes import generate_recipe as command
from vanet.networks.base import KinematicsNetwork

FIG8C = CONFIGS / "fig8c.yaml"
#: A rank's network fails at this call: mid-run (Fig. 8(c) calls it ~100 times).
FAULT_AT = 30
#: The group timeout T of the fault tests [s]: long enough for a loaded 2-core machine.
TIMEOUT = 6.0


def subsystem_labels(cfg) -> list[str]:
    """The labels of the config's subsystems, base outwards."""
    return [p.label(cfg.arm.n_joints) for p in cfg.virtual_points()]


class Faulty(KinematicsNetwork):
    """A subsystem network that dies (SIGKILL) or stalls (SIGSTOP) at its ``at``-th call."""

    def __init__(self, inner: KinematicsNetwork, how: str, at: int, note: Path):
        super().__init__(inner.points, inner.n_joints, inner.task_dim)
        self.inner, self.how, self.at, self.note, self.calls = inner, how, at, note, 0

    def _call(self) -> None:
        self.calls += 1
        if self.calls == self.at:
            self.note.write_text(str(time.time()))
            os.kill(os.getpid(), signal.SIGKILL if self.how == "die" else signal.SIGSTOP)

    def forward(self, theta: torch.Tensor) -> torch.Tensor:
        self._call()
        return self.inner(theta)

    def points_and_jacobian(self, theta: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        # The inner network's own (closed-form) call, as the other rank makes it: the generic
        # autograd path's first use imports sympy (seconds on a loaded machine), which would skew
        # this rank against the other by more than the T/2 of the first collective.
        self._call()
        return self.inner.points_and_jacobian(theta)


def build_faulty(cfg, how: str, note: Path, subsystems=None, goals=None, exchange=None):
    """The command's build, with rank 1's network made :class:`Faulty`."""
    gen, theta0 = command.build(cfg, subsystems=subsystems, goals=goals, exchange=exchange)
    if parallel.Rank.from_env().rank == 1:
        group = gen.groups[0]
        group.network = Faulty(group.network, how, FAULT_AT, note)
    return gen, theta0


def lost_rank(checkpoint: str, how: str, partial: str) -> dict:
    """Fig. 8(c) on 2 ranks with rank 1 :class:`Faulty`: the error and when spawn raised it."""
    cfg = load_config(FIG8C, command.GenerateConfig, [f"generation.network={checkpoint}"])
    note = Path(partial).with_name("fault")
    args = (
        build_faulty,
        (cfg, how, note),
        subsystem_labels(cfg),
        1,
        "subsystems",
        TIMEOUT,
        partial,
    )
    try:
        parallel.spawn(parallel.generate, 2, args, timeout=TIMEOUT)
    except Exception as exc:  # noqa: BLE001 - the test checks the type
        return {"error": type(exc).__name__, "message": str(exc), "ended": time.time()}
    return {"error": None, "message": "", "ended": time.time()}
