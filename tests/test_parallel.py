"""Distributed subsystems (vanet.parallel): the in-process trajectory, own networks, lost ranks.

Every multi-process test runs 2 or 3 ranks on 127.0.0.1 through :func:`vanet.parallel.spawn`,
bounded by the group's timeout; the ``no_orphans`` fixture checks that no child process of the
test outlives it.
"""

from __future__ import annotations

import json
import math
import os
import re
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest
import torch
import torch.distributed as dist
from conftest import CONFIGS, ROOT
from parallel_cases import FIG8C, TIMEOUT, lost_rank, subsystem_labels

from vanet import parallel
from vanet.app.cli import main
from vanet.app.config import load_config
from vanet.app.recipes import generate_recipe as command
from vanet.errors import ConfigError
from vanet.generation import FIELDS
from vanet.networks.persistence import save_network
from vanet.training.trainer import NetworkOptions

#: float64 trajectories of ~30 steps whose sums are added in another order across ranks: the
#: difference is a few ulp per step (~1e-14 seen), the issue's bound is 1e-10. (Fig. 8(c)'s first
#: arrival, ``stop: goal``; the run on to its rest takes 291 steps into the singular end A → ∞,
#: which amplifies the rounding: there the ranks must agree on the statuses, steps and arrival.)
TOL = 1e-10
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
    arm = scene.arm.build()
    net = NetworkOptions("cumulative").build(arm, scene.virtual_points())
    net.set_link_lengths(arm.lengths())
    path = tmp_path_factory.mktemp("ckpt") / "checkpoint.pt"
    save_network(net, path, arm)
    return path


@pytest.fixture(scope="module")
def fig8c(checkpoint):
    """Fig. 8(c) up to its first arrival, with the checkpoint's networks, and its in-process run."""
    over = [f"generation.network={checkpoint}", "generation.solver.stop=goal"]
    cfg = load_config(FIG8C, command.GenerateConfig, over)
    gen, theta0 = command.build(cfg)
    return cfg, gen.run(theta0)


@pytest.mark.slow
@pytest.mark.parametrize("nproc", [2, 3])
def test_distributed_equals_in_process_and_ranks_hold_their_own(fig8c, nproc):
    cfg, ref = fig8c
    labels = subsystem_labels(cfg)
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


@pytest.mark.slow
def test_distributed_run_to_rest_ends_as_in_process(checkpoint):
    cfg = load_config(FIG8C, command.GenerateConfig, [f"generation.network={checkpoint}"])
    gen, theta0 = command.build(cfg)
    ref = gen.run(theta0)
    results = parallel.spawn(
        parallel.generate, 2, (command.build, (cfg,), subsystem_labels(cfg), 1), timeout=60.0
    )
    for r in results:
        traj = r.trajectory
        assert traj.status == ref.status and torch.equal(traj.steps, ref.steps)
        torch.testing.assert_close(traj.arrival, ref.arrival, rtol=0, atol=TOL)
        for name in TENSORS:
            assert torch.equal(getattr(traj, name), getattr(results[0].trajectory, name)), name


#: :func:`lost_rank` in a fresh interpreter, as ``vanet generate --nproc 2`` runs, so that what
#: reaches its stderr (the resource tracker's warnings at exit included) can be read.
LOST_RANK = """
import json, sys
import parallel_cases as t

print(json.dumps(t.lost_rank(*sys.argv[1:])))
"""


@pytest.mark.slow
@pytest.mark.parametrize("how", ["die", "stop"])
def test_lost_rank_ends_the_others_with_the_error_and_a_partial_trajectory(
    fig8c, checkpoint, tmp_path, how
):
    cfg, ref = fig8c
    labels = subsystem_labels(cfg)
    partial = tmp_path / "partial"
    if how == "die":
        out = lost_rank(str(checkpoint), how, str(partial))
    else:  # SIGSTOP, as the issue did; in a subprocess to read its stderr
        env = {**os.environ, "PYTHONPATH": os.pathsep.join([str(ROOT / "tests"), str(ROOT)])}
        run = subprocess.run(
            [sys.executable, "-c", LOST_RANK, str(checkpoint), how, str(partial)],
            env=env,
            capture_output=True,
            text=True,
            timeout=300,
        )
        assert run.returncode == 0, run.stderr
        # Nothing reaches the user but the error: no leaked-semaphore warning of the resource
        # tracker about the killed rank.
        assert "resource_tracker" not in run.stderr and "leaked" not in run.stderr
        out = json.loads(run.stdout)
    assert out["error"] == "ExchangeError"
    fault = float((tmp_path / "fault").read_text())
    # A death is seen at once, a stop after T/2 in the collective; then T/2 for the roll call
    # (docs/parallel.md). 2 s more: the survivor's way to the collective it waits in (one flow
    # evaluation), saving ~30 rows and stopping two processes on a loaded 2-core machine
    # (measured 0.2-0.4 s; ~4 s while the ranks still tore torch's group down at exit).
    bound = (TIMEOUT / 2 if how == "die" else TIMEOUT) + 2.0
    assert out["ended"] - fault < bound
    block = parallel.partition(len(labels), 2)[1]
    msg = out["message"]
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


def late_join(delay: float, timeout: float) -> float:
    """Rank 1 joins ``delay`` s after rank 0; then one all-reduce of ones."""
    if parallel.Rank.from_env().rank == 1:
        time.sleep(delay)
    with parallel.process_group(timeout):
        x = torch.ones(1)
        dist.all_reduce(x)
        return float(x)


@pytest.mark.slow
def test_a_rank_that_joins_later_than_the_timeout_is_waited_for():
    # Starting a rank (importing torch) may take longer than T/2 on a loaded machine: joining
    # waits up to parallel.STARTUP, and only the collectives afterwards wait T/2.
    assert parallel.spawn(late_join, 2, (3.0, 4.0), timeout=4.0) == [2.0, 2.0]


@pytest.mark.parametrize(
    ("call", "message"),
    [
        (lambda: parallel.partition(5, 8, "subsystems"), "cannot split 5 subsystems among 8"),
        (lambda: parallel.partition(5, 0), "nproc: must be >= 1"),
        (lambda: parallel.spawn(late_join, 0, (0.0, 1.0)), "nproc: must be >= 1, got 0"),
        (lambda: parallel.spawn(late_join, 2, (0.0, 1.0), math.inf), "timeout: must be a finite"),
        (lambda: parallel.spawn(late_join, 2, (0.0, 1.0), -1.0), "timeout: must be a finite"),
        (lambda: parallel.spawn(late_join, 2, (0.0, 1.0), 1e300), "timeout: 1e+300 s is too large"),
    ],
)
def test_bad_arguments_are_one_line_config_errors(call, message):
    with pytest.raises(ConfigError, match=re.escape(message)) as info:
        call()
    assert "\n" not in str(info.value)


@pytest.mark.slow
def test_sharded_batch_equals_the_single_process_batch(tmp_path):
    base = [str(CONFIGS / "fig8a.yaml"), "--set", "generation.random_goals=6", "--quiet"]
    assert main(["generate", *base, "--out", str(tmp_path / "one")]) == 0
    sharded = ["--nproc", "2", "--split", "goals", "--out", str(tmp_path / "two")]
    assert main(["generate", *base, *sharded]) == 0
    one = np.load(tmp_path / "one" / "trajectory.npz")
    two = np.load(tmp_path / "two" / "trajectory.npz")
    assert sorted(one.files) == sorted(two.files)
    for name in one.files:
        if one[name].dtype.kind in "USO":  # the status, which backend ran and why: the same words
            assert np.array_equal(two[name], one[name]), name
        else:
            np.testing.assert_allclose(two[name], one[name], rtol=0, atol=TOL)
