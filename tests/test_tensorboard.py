"""TensorBoard events of every run, read back with TensorBoard's classic loader.

``EventAccumulator.Scalars`` only sees ordinary scalars (``simple_value``, float32), the kind
TensorBoard's default fast loader shows too; the values must equal the run's result rounded to
float32, at every step and with no step twice.
"""

from __future__ import annotations

import math
import time

import numpy as np
import pytest
import torch
from conftest import CONFIGS
from tensorboard.backend.event_processing.event_accumulator import EventAccumulator

from vanet.app.cli import main
from vanet.app.config import load_config
from vanet.app.recipes import generate_recipe as command
from vanet.app.recipes.control_recipe import ControlConfig, run_config
from vanet.app.recipes.train_recipe import TrainConfig, train
from vanet.training import backprop as training
from vanet.viz import tb_events as tblog


def events(directory) -> EventAccumulator:
    acc = EventAccumulator(str(directory), size_guidance={"scalars": 0})  # 0: keep every event
    acc.Reload()
    return acc


def read(acc: EventAccumulator, tag: str) -> tuple[list[int], list[float]]:
    found = acc.Scalars(tag)
    return [e.step for e in found], [e.value for e in found]


def f32(x) -> list[float]:
    """The values a float32 ``simple_value`` holds (IEEE round to nearest, as TensorBoard's)."""
    return np.asarray(torch.as_tensor(x), dtype=np.float64).astype(np.float32).tolist()


def train_config(*overrides: str) -> TrainConfig:
    base = ("network.kind=cumulative", "training.iterations=8", "training.checkpoint_every=3")
    return load_config(CONFIGS / "train.yaml", TrainConfig, [*base, *overrides])


@pytest.fixture(scope="module")
def trained(tmp_path_factory):
    """An 8-iteration Fig. 5(a) run with a validation set, written to a run directory."""
    out = tmp_path_factory.mktemp("runs") / "train"
    return train(train_config("data.validation=50"), out, progress=False)


def test_training_scalars_equal_the_history(trained):
    acc = events(trained.out / "tb")
    h, net = trained.history, trained.network
    assert "loss/E_v" in acc.Tags()["scalars"]
    steps, loss = read(acc, "loss/E_v")
    assert steps == list(range(9))  # iteration 0 (before training) .. 8
    assert loss == f32(h.loss)
    for i in range(len(net.points)):
        label = tblog.tags(net.points, net.n_joints)[i]
        assert read(acc, f"loss/{label}")[1] == f32(h.subsystem_loss[:, i])
        assert read(acc, f"validation_rmse_mm/{label}")[1] == f32(1000 * h.validation_rmse[:, i])
    for w, name in enumerate(net.weight_names):
        assert read(acc, f"weight/{name}")[1] == f32(h.weights[:, w])
        assert read(acc, f"true/{name}")[1] == f32(trained.targets[w].expand(9))
    assert read(acc, "weight_error/max")[1] == f32(
        (h.weights - trained.targets).abs().max(-1).values
    )


def test_a_resumed_training_logs_every_iteration_once(trained, tmp_path, monkeypatch):
    out = tmp_path / "resumed"
    iterate, calls = training.iterate, []

    def interrupted(*args):
        calls.append(1)
        if len(calls) == 5:  # during iteration 5: the checkpoint holds iteration 3, 4 is logged
            raise KeyboardInterrupt
        iterate(*args)

    monkeypatch.setattr(training, "iterate", interrupted)
    with pytest.raises(KeyboardInterrupt):
        train(train_config("data.validation=50"), out, progress=False)
    monkeypatch.setattr(training, "iterate", iterate)
    # TensorBoard reads a directory's event files in name order, and a name starts with the
    # second it was made in, then a per-process counter compared as text ("10" < "9"): a resume
    # within the same second as its interruption (only a test is that fast) could be read first.
    time.sleep(max(0.0, math.ceil(time.time()) - time.time()) + 0.01)
    train(train_config("data.validation=50"), out, resume=True, progress=False)
    acc = events(out / "tb")
    for tag in acc.Tags()["scalars"]:
        steps, _ = read(acc, tag)
        assert steps == list(range(9)), tag  # iteration 4 of the first try purged, none twice
    assert read(acc, "loss/E_v")[1] == f32(trained.history.loss)


@pytest.mark.slow
def test_generation_scalars_equal_the_trajectory(tmp_path):
    cfg = load_config(CONFIGS / "fig8c.yaml", command.GenerateConfig)  # ten subsystems
    gen, theta0 = command.build(cfg)
    traj = gen.run(theta0)
    assert tblog.generation(tmp_path, traj, cfg.virtual_points(), cfg.arm.n_joints) == [tmp_path]
    labels = tblog.tags(cfg.virtual_points(), cfg.arm.n_joints)
    acc = events(tmp_path)
    rows = int(traj.steps[0]) + 1
    steps, v = read(acc, "V")
    assert steps == list(range(rows))
    assert v == f32(traj.V[0])
    for tag in ("A", "s", "delta"):
        assert read(acc, tag)[1] == f32(getattr(traj, tag)[0]), tag
    error = (traj.targets[0] - traj.points[0]).norm(dim=-1)  # (T, n) [m]
    assert len(labels) == 10 and labels[-1] == "10_end-effector"
    for k, label in enumerate(labels):
        assert read(acc, f"E/{label}")[1] == f32(traj.E[0, :, k])
        assert read(acc, f"lambda/{label}")[1] == f32(traj.lam[0, :, k])
        assert read(acc, f"error_mm/{label}")[1] == f32(1000 * error[:, k])


def test_a_generated_batch_logs_each_element_as_its_own_run(tmp_path, monkeypatch):
    monkeypatch.setattr(command.viz, "animation", lambda *a, **k: None)  # the GIF: 2/3 of the time
    out = tmp_path / "batch"
    args = ["generate", str(CONFIGS / "fig8a.yaml"), "--out", str(out), "--quiet"]
    assert main([*args, "--set", "generation.random_goals=3"]) == 0
    data = np.load(out / "trajectory.npz")
    assert sorted(p.name for p in (out / "tb").iterdir()) == ["element0", "element1", "element2"]
    for b in range(3):
        steps, v = read(events(out / "tb" / f"element{b}"), "V")
        rows = int(data["steps"][b]) + 1  # each element's own rows, without the padding
        assert steps == list(range(rows)) and v == f32(data["V"][b, :rows])


def test_control_scalars_equal_the_result_against_t_in_ms(tmp_path):
    out = tmp_path / "fig12b"
    args = ["control", str(CONFIGS / "fig12b.yaml"), "--out", str(out), "--quiet"]
    assert main([*args, "--set", "control.t_final=0.2"]) == 0
    cfg = load_config(out / "config.yaml", ControlConfig)
    result = run_config(cfg)  # deterministic: the same samples as the command's
    acc = events(out / "tb")
    steps, h = read(acc, "energy/H")
    assert steps == tblog.milliseconds(result.t) == [round(1000 * t) for t in result.t.tolist()]
    assert h == f32(result.H)
    for name in ("K", "U", "E", "Q", "dissipated"):
        assert read(acc, f"energy/{name}")[1] == f32(getattr(result, name)), name
    for name in ("mu", "displacement", "manipulability"):
        assert read(acc, name)[1] == f32(getattr(result, name)), name
    error = (result.targets[None] - result.points).norm(dim=-1)  # (T, n) [m]
    for k, label in enumerate(tblog.tags(cfg.virtual_points(), cfg.arm.n_joints)):
        assert read(acc, f"error_mm/{label}")[1] == f32(1000 * error[:, k])


def test_sample_times_closer_than_a_millisecond_get_distinct_steps():
    t = torch.tensor([0.0, 0.0104, 0.0106, 0.0200, 0.0201, 0.0202])
    assert tblog.milliseconds(t) == [0, 10, 11, 20, 21, 22]
