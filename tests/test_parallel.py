"""Distributed subsystems (vanet.parallel): the in-process trajectory, own networks, lost ranks.

Every multi-process test runs 2 or 3 ranks on 127.0.0.1 through :func:`vanet.parallel.spawn`,
bounded by the group's timeout; the ``no_orphans`` fixture checks that no child process of the
test outlives it.
"""

from __future__ import annotations

import dataclasses
import os
import signal
import sys
import time
from pathlib import Path

import numpy as np
import pytest
import torch
from conftest import CONFIGS

from vanet import parallel
from vanet.checkpoint import save_checkpoint
from vanet.cli import main
from vanet.commands import generate as command
from vanet.config import load_config, to_dict
from vanet.errors import ExchangeError
from vanet.generation import FIELDS
from vanet.networks.base import KinematicsNetwork
from vanet.training import TrainConfig, build_network

FIG8C = CONFIGS / "fig8c.yaml"
#: float64 trajectories of ~30 steps whose sums are added in another order across ranks: the
#: difference is a few ulp per step (~1e-14 seen), the issue's bound is 1e-10.
TOL = 1e-10
#: A rank's network fails at this call: mid-run (Fig. 8(c) calls it ~100 times).
FAULT_AT = 30
#: The group timeout T of the fault tests [s]: long enough for a loaded 2-core machine.
TIMEOUT = 6.0
TENSORS = [*FIELDS, "steps"]


def _children() -> set[int]:
    """Pids of this process's children (not yet reaped), from /proc.

    multiprocessing's resource tracker, which lives as long as this process, is not counted.
    """
    me, found = os.getpid(), set()
    for entry in Path("/proc").iterdir():
        if entry.name.isdigit():
            try:
                stat = (entry / "stat").read_text()
                cmdline = (entry / "cmdline").read_bytes()
            except OSError:
                continue
            parent = int(stat.rsplit(")", 1)[1].split()[1])
            if parent == me and b"multiprocessing.resource_tracker" not in cmdline:
                found.add(int(entry.name))
    return found


@pytest.fixture(autouse=True)
def no_orphans():
    """No child process started by the test is left when it ends."""
    if not sys.platform.startswith("linux"):
        yield
        return
    before = _children()
    yield
    assert _children() - before == set()


@pytest.fixture(scope="module")
def checkpoint(tmp_path_factory) -> Path:
    """A Fig. 5(a) checkpoint of Fig. 8(c)'s ten subsystems with the exact link lengths.

    Its per-subsystem weights let the test count what each rank holds.
    """
    scene = load_config(FIG8C, command.GenerateConfig)
    train = load_config(CONFIGS / "train.yaml", TrainConfig, ["network.kind=cumulative"])
    train = dataclasses.replace(train, points=scene.points)
    arm = train.arm.build()
    net = build_network(train, arm)
    net.set_link_lengths(arm.lengths())
    path = tmp_path_factory.mktemp("ckpt") / "checkpoint.pt"
    payload = {
        "kind": net.kind,
        "config": to_dict(train),
        "network": net.state_dict(),
        "optimizer": {},
        "scheduler": None,
        "iteration": 0,
        "rng": torch.Generator().get_state(),
        "history": {},
    }
    save_checkpoint(path, payload)
    return path


@pytest.fixture(scope="module")
def fig8c(checkpoint):
    """Fig. 8(c) with the checkpoint's networks and its in-process trajectory."""
    cfg = load_config(FIG8C, command.GenerateConfig, [f"generation.network={checkpoint}"])
    gen, theta0 = command.build(cfg)
    return cfg, gen.run(theta0)


def _labels(cfg) -> list[str]:
    return [p.label(cfg.arm.n_joints) for p in cfg.virtual_points()]


@pytest.mark.parametrize("nproc", [2, 3])
def test_distributed_equals_in_process_and_ranks_hold_their_own(fig8c, nproc):
    cfg, ref = fig8c
    labels = _labels(cfg)
    results = parallel.spawn(
        parallel.generate, nproc, (command.build, (cfg,), labels, 1), timeout=60.0
    )
    blocks = parallel.partition(len(labels), nproc)
    full = command.load_networks(cfg, cfg.arm.build())
    total = sum(p.numel() for p in full.parameters())
    assert sum(r.parameters for r in results) == total
    for r in results:
        # Only its own subsystems' networks, with their own weights (Fig. 5(a): one per link).
        assert r.held == tuple(labels[k] for k in blocks[r.rank])
        own = full.select(list(blocks[r.rank]))
        assert r.parameters == sum(p.numel() for p in own.parameters()) < total
        traj = r.trajectory
        assert traj.status == ref.status
        for name in TENSORS:
            # W = w/|X* - X| (the inverse-distance schedule) reaches 1e4 near the goal, where an
            # ulp of X moves it by w ulp/|X* - X|^2: compare it relative (as its distance).
            tol = {"rtol": TOL, "atol": 0.0} if name == "weights" else {"rtol": 0.0, "atol": TOL}
            torch.testing.assert_close(getattr(traj, name), getattr(ref, name), **tol)
        # Each rank's copies of θ, u (θ = ḡ(u)) and Λ, and everything else, are bitwise equal.
        for name in TENSORS:
            assert torch.equal(getattr(traj, name), getattr(results[0].trajectory, name)), name


class Faulty(KinematicsNetwork):
    """A subsystem network that dies (SIGKILL) or stalls (sleeps) at its ``at``-th call."""

    def __init__(self, inner: KinematicsNetwork, how: str, at: int, note: Path):
        super().__init__(inner.points, inner.n_joints, inner.task_dim)
        self.inner, self.how, self.at, self.note, self.calls = inner, how, at, note, 0

    def forward(self, theta: torch.Tensor) -> torch.Tensor:
        self.calls += 1
        if self.calls == self.at:
            self.note.write_text(str(time.time()))
            if self.how == "die":
                os.kill(os.getpid(), signal.SIGKILL)
            time.sleep(600)
        return self.inner(theta)


def build_faulty(cfg, how: str, note: Path, subsystems=None, goals=None, exchange=None):
    """The command's build, with rank 1's network made :class:`Faulty`."""
    gen, theta0 = command.build(cfg, subsystems=subsystems, goals=goals, exchange=exchange)
    if parallel.Rank.from_env().rank == 1:
        group = gen.groups[0]
        group.network = Faulty(group.network, how, FAULT_AT, note)
    return gen, theta0


@pytest.mark.parametrize("how", ["die", "stall"])
def test_lost_rank_ends_the_others_with_the_error_and_a_partial_trajectory(fig8c, tmp_path, how):
    cfg, ref = fig8c
    labels = _labels(cfg)
    note, partial = tmp_path / "fault", tmp_path / "partial"
    args = (build_faulty, (cfg, how, note), labels, 1, "subsystems", TIMEOUT, partial)
    with pytest.raises(ExchangeError) as info:
        parallel.spawn(parallel.generate, 2, args, timeout=TIMEOUT)
    ended = time.time()
    # Within T of the fault: T/2 waiting in the collective (a stall; a death is seen at once),
    # T/2 for the roll call; 5 s more for saving the partial file and the processes' exit.
    assert ended - float(note.read_text()) < TIMEOUT + 5.0
    block = parallel.partition(len(labels), 2)[1]
    msg = str(info.value)
    assert parallel.describe_block(block, labels) in msg
    assert ("killed by SIGKILL" if how == "die" else "did not end and was killed") in msg
    saved = partial / "trajectory.npz"
    assert str(saved) in msg
    # The saved rows are the in-process trajectory's first rows, for all ten subsystems.
    data = np.load(saved)
    rows = data["theta"].shape[1]
    assert 1 < rows < ref.theta.shape[1]
    for name in ("theta", "points", "E", "lambda", "V"):
        field = "lam" if name == "lambda" else name
        np.testing.assert_allclose(data[name], getattr(ref, field)[:, :rows], rtol=0, atol=TOL)


def test_sharded_batch_equals_the_single_process_batch(tmp_path):
    base = [str(CONFIGS / "fig8a.yaml"), "--set", "generation.random_goals=6", "--quiet"]
    assert main(["generate", *base, "--out", str(tmp_path / "one")]) == 0
    sharded = ["--nproc", "2", "--split", "goals", "--out", str(tmp_path / "two")]
    assert main(["generate", *base, *sharded]) == 0
    one = np.load(tmp_path / "one" / "trajectory.npz")
    two = np.load(tmp_path / "two" / "trajectory.npz")
    assert sorted(one.files) == sorted(two.files)
    assert list(two["status"]) == list(one["status"])
    for name in one.files:
        if name != "status":
            np.testing.assert_allclose(two[name], one[name], rtol=0, atol=TOL)
