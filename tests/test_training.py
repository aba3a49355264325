"""Training mode: the paper's convergence claims, checkpoints, resume, the commands (TensorBoard:
test_tensorboard.py)."""

from __future__ import annotations

import runpy
import shutil
import sys

import pytest
import torch
from conftest import CONFIGS, ROOT

from vanet.app.cli import main
from vanet.app.config import load_config
from vanet.app.recipes.train_recipe import TrainConfig, train
from vanet.app.run_directory import MARKER
from vanet.arms import Link, PlanarArm
from vanet.arms.virtual import VirtualPoint
from vanet.errors import CheckpointError
from vanet.networks.persistence import load_network
from vanet.training import backprop as training
from vanet.training.checkpoint import FILE, read_checkpoint

DEFAULT = CONFIGS / "train.yaml"
PAPER = tuple([VirtualPoint.joint(j) for j in range(2, 6)] + [VirtualPoint(5)])


def config(*overrides: str) -> TrainConfig:
    return load_config(DEFAULT, TrainConfig, overrides)


@pytest.fixture(scope="module")
def paper_runs():
    """Both Fig. 5 networks trained with the default config (the paper's settings)."""
    return {
        kind: train(config(f"network.kind={kind}"), progress=False)
        for kind in ("cumulative", "recursive")
    }


def first_below(result, tol: float) -> int:
    err = (result.history.weights - result.targets).abs().max(dim=-1).values
    return int(torch.nonzero(err < tol)[0])


def test_default_config_is_the_papers_setup():
    cfg = config()
    assert cfg.network.kind == "recursive" and cfg.network.init == (0.0, 1.0)
    assert cfg.training.lr == 1.0e-5 and cfg.training.iterations == 100
    assert cfg.data.grid == (0.0, 0.5, 1.0, 1.5, 2.0)
    assert cfg.arm.build().lengths().tolist() == [0.4] * 5
    assert cfg.virtual_points() == PAPER


@pytest.mark.slow
def test_paper_settings_converge_to_the_link_lengths_in_100_iterations(paper_runs):
    for result in paper_runs.values():
        h = result.history
        assert h.iteration[-1] == 100
        # "Orders of magnitude": measured 9 (Fig. 5(a)) and 24 (Fig. 5(b)); the printed rate
        # without momentum gives about two (test below).
        assert h.loss[-1] < 1e-6 * h.loss[0]
        # The paper: every weight "converged to the corresponding link length l_i after 100
        # learning iterations"; 1e-3 m is the issue's reading of "converged".
        assert result.weight_error() < 1e-3
        assert result.targets.tolist() == [0.4] * len(result.targets)
        learned = result.network.learned_link_lengths()
        assert ((learned - 0.4).abs() < 1e-3).sum() == 15  # every defined estimate, n(n+1)/2


def test_fig5b_learns_faster_than_fig5a(paper_runs):
    a, b = paper_runs["cumulative"].history, paper_runs["recursive"].history
    assert (b.loss[1:] < a.loss[1:]).all()  # Fig. 6: the dashed line below the solid one
    assert (
        first_below(paper_runs["recursive"], 1e-3) < first_below(paper_runs["cumulative"], 1e-3) / 2
    )


@pytest.mark.slow
def test_midpoint_weights_learn_their_share_of_the_link():
    """Fig. 8(c)'s set: a weight ending or starting at a midpoint learns half the link, 0.2 m."""
    points = "[" + ", ".join(f"{{midpoint: {k}}}, {{joint: {k + 1}}}" for k in range(1, 5))
    result = train(config(f"points={points}, {{midpoint: 5}}, end-effector]"), progress=False)
    assert result.targets.tolist() == [0.2] * 10  # every link split in two halves
    assert result.weight_error() < 1e-3  # the paper's settings, as for the joints (measured 6e-7)
    assert ((result.network.learned_link_lengths() - 0.4).abs().nan_to_num() < 1e-3).all()


@pytest.mark.slow
def test_printed_rate_without_momentum_stops_short():
    """The investigation of docs/training.md: lr 1e-5 alone leaves both networks far off."""
    for kind in ("cumulative", "recursive"):
        result = train(config(f"network.kind={kind}", "training.momentum=0.0"), progress=False)
        assert result.weight_error() > 3e-3  # measured 0.09 m (5(a)) and 6e-3 m (5(b))


@pytest.mark.slow
def test_fig3_network_reaches_its_validation_error():
    cfg = config(
        "network.kind=mlp",
        "network.hidden=[32, 32]",
        "training.optimizer=adam",
        "training.lr=1.0e-2",
        "training.schedule=cosine",
        "data.validation=1000",
    )
    h = train(cfg, progress=False).history
    rms_mm = 1000 * h.validation_rmse[-1]
    # Measured 5.6, 10.8, 15.6, 20.0, 27.6 mm (joints 2-5, end-effector) on 1000 held-out postures
    # in [0, 2]^5 after 100 iterations (docs/training.md); 35 mm bounds the worst and 8 mm the
    # first point with room for platform rounding over 2500 Adam steps.
    assert rms_mm.max() < 35.0 and rms_mm[0] < 8.0
    assert (h.validation_rmse[-1] < 0.1 * h.validation_rmse[0]).all()


@pytest.fixture(scope="module")
def short_run(tmp_path_factory):
    """A 12-iteration Fig. 5(a) run written to a run directory, checkpoints every 5."""
    out = tmp_path_factory.mktemp("runs") / "short"
    cfg = config("network.kind=cumulative", "training.iterations=12", "training.checkpoint_every=5")
    return train(cfg, out, progress=False)


def test_run_directory_holds_checkpoint_events_history_and_curve(short_run):
    names = {p.name for p in short_run.out.iterdir()}
    assert names == {
        FILE,
        "config.yaml",
        "tb",
        "history.npz",
        "history.json",
        "learning_curve.png",
        MARKER,
    }
    assert load_config(short_run.out / "config.yaml", TrainConfig).network.kind == "cumulative"


def test_checkpoint_round_trips_exactly(short_run):
    payload = read_checkpoint(short_run.out / FILE)
    assert payload["iteration"] == 12 and payload["network"]["kind"] == "cumulative"
    net = load_network(
        short_run.out / FILE, arm=PlanarArm.uniform(5, 0.4), points=PAPER, kind="cumulative"
    )
    trained = short_run.network.state_dict()
    assert net.state_dict().keys() == trained.keys()
    assert all(torch.equal(v, trained[k]) for k, v in net.state_dict().items())
    theta = torch.rand(20, 5, dtype=torch.float64, requires_grad=True)
    out = net(theta)
    assert torch.equal(out, short_run.network(theta))
    assert not any(p.requires_grad for p in net.parameters())  # frozen for the generation mode
    out.sum().backward()  # ... but differentiable in its input: δ = -∂E/∂θ
    assert theta.grad is not None and theta.grad.abs().sum() > 0


def test_resume_after_an_interruption_equals_an_uninterrupted_run(
    short_run, tmp_path, monkeypatch, capsys
):
    cfg = config("network.kind=cumulative", "training.iterations=12", "training.checkpoint_every=5")
    out = tmp_path / "resumed"
    iterate, calls = training.iterate, []

    def interrupted(*args):
        calls.append(1)
        if len(calls) == 8:  # during iteration 8: the checkpoint holds iteration 5
            raise KeyboardInterrupt
        iterate(*args)

    monkeypatch.setattr(training, "iterate", interrupted)
    with pytest.raises(KeyboardInterrupt) as stopped:
        train(cfg, out, progress=False)
    # What is kept rides on the interrupt, for the command line to say (with --resume: the CLI test
    # in test_run_ownership); the library prints nothing.
    assert stopped.value.kept == f"{out} keeps the checkpoint of iteration 5"  # type: ignore[attr-defined]
    assert capsys.readouterr().err == ""
    assert read_checkpoint(out / FILE)["iteration"] == 5
    monkeypatch.setattr(training, "iterate", iterate)
    resumed = train(cfg, out, resume=True, progress=False)
    # Bitwise: the same weights, momentum buffers and shuffling state continue the same arithmetic.
    assert torch.equal(resumed.network.weight, short_run.network.weight)
    for a, b in zip(resumed.history, short_run.history):
        assert torch.equal(a, b) if a is not None else b is None


@pytest.mark.slow
def test_resume_may_extend_the_iterations(tmp_path):
    full = train(config("training.iterations=8"), progress=False)
    out = tmp_path / "extend"
    train(config("training.iterations=3"), out, progress=False)
    more = train(config("training.iterations=8"), out, resume=True, progress=False)
    assert torch.equal(more.network.weight, full.network.weight)


@pytest.mark.parametrize(
    ("damage", "message"),
    [
        (
            lambda b: b[: len(b) // 2],
            "corrupt checkpoint (checksum mismatch: truncated or modified)",
        ),
        (
            lambda b: b[:-100] + bytes([b[-100] ^ 1]) + b[-99:],
            "corrupt checkpoint (checksum mismatch",
        ),
        (lambda b: b"not a checkpoint", "not a vanet checkpoint"),
        (lambda b: b[b.index(b"PK") :], "not a vanet checkpoint"),  # a bare torch.save file
    ],
    ids=["truncated", "flipped-bit", "garbage", "bare-torch-file"],
)
def test_corrupt_checkpoints_are_refused_in_one_line(short_run, tmp_path, damage, message):
    bad = tmp_path / "bad.pt"
    bad.write_bytes(damage((short_run.out / FILE).read_bytes()))
    for load in (read_checkpoint, load_network):
        with pytest.raises(CheckpointError) as info:
            load(bad)
        text = str(info.value)
        assert "\n" not in text and text.startswith(f"{bad}: {message}")


@pytest.mark.parametrize(
    ("kwargs", "message"),
    [
        ({"kind": "recursive"}, "holds a 'cumulative' network, not 'recursive'"),
        (
            {"arm": PlanarArm.uniform(3, 0.4)},
            "trained for a 5-link arm with l = 2 and link lengths [0.4, 0.4, 0.4, 0.4, 0.4] m, not a 3-link",
        ),
        ({"arm": PlanarArm([Link(0.4)] * 4 + [Link(0.5)])}, "[0.4, 0.4, 0.4, 0.4, 0.5] m"),
        (
            {"points": PAPER[:2]},
            "holds subsystems [joint 2, joint 3, joint 4, joint 5, end-effector], not [joint 2, joint 3]",
        ),
    ],
    ids=["kind", "arm", "lengths", "points"],
)
def test_mismatched_checkpoints_are_refused_in_one_line(short_run, kwargs, message):
    with pytest.raises(CheckpointError) as info:
        load_network(short_run.out / FILE, **kwargs)
    text = str(info.value)
    assert "\n" not in text and message in text


def test_resume_refuses_another_config_and_a_missing_checkpoint(short_run, tmp_path, capsys):
    other = config(
        "network.kind=recursive", "training.iterations=12", "training.checkpoint_every=5"
    )
    with pytest.raises(
        CheckpointError, match="was trained with network.kind = 'cumulative', not 'recursive'"
    ):
        train(other, short_run.out, resume=True, progress=False)
    out = tmp_path / "none"
    assert main(["train", str(DEFAULT), "--out", str(out), "--resume", "--quiet"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert err == [f"vanet: error: {out / FILE}: no checkpoint there"]
    assert not out.exists()


@pytest.mark.slow
def test_script_without_arguments_trains_the_default(tmp_path, monkeypatch, capsys):
    shutil.copytree(CONFIGS, tmp_path / "configs")
    monkeypatch.chdir(tmp_path)
    monkeypatch.setattr(sys, "argv", ["train.py", "--quiet"])
    with pytest.raises(SystemExit) as info:
        runpy.run_path(str(ROOT / "scripts" / "train.py"), run_name="__main__")
    assert info.value.code == 0
    run = tmp_path / "runs" / "train"
    assert {FILE, "tb", "learning_curve.png"} <= {p.name for p in run.iterdir()}
    assert "recursive: E_v" in capsys.readouterr().out
    assert read_checkpoint(run / FILE)["iteration"] == 100


@pytest.mark.slow
def test_config_option_and_fig6_comparison(tmp_path):
    out = tmp_path / "fig6"
    args = ["train", "--config", str(CONFIGS / "fig6.yaml"), "--set", "training.iterations=3"]
    assert main([*args, "--out", str(out), "--quiet"]) == 0
    assert (out / "learning_curves.png").is_file() and (out / "config.yaml").is_file()
    for kind in ("cumulative", "recursive"):
        assert read_checkpoint(out / kind / FILE)["network"]["kind"] == kind


def test_fig5_network_on_an_orientation_arm_is_a_config_error(tmp_path, capsys):
    assert (
        main(["train", str(DEFAULT), "--set", "arm.orientation=true", "--out", str(tmp_path / "x")])
        == 2
    )
    err = capsys.readouterr().err
    assert "network.kind: 'recursive' (Fig. 5) needs a planar arm with position coordinates" in err
    assert not (tmp_path / "x").exists()
