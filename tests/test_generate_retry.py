"""`generation.retry` of `vanet generate` on pose coordinates (vanet.generation.pose_solve.retry_misses).

Goals 266, 545 and 754 of `benchmarks/poses.py` (seed 2026) on the iiwa14, the flange alone with
`solve_poses`' planner (W = diag(1 N/m, 0.1 N·m/rad), inverse-distance, floor 1e-4, λ(0) = 100,
tol 1e-3): the first motion reaches 266, leaves 545 at a joint limit 33° from its orientation
(the retry reaches it) and 754 2.1° short (the retry is worse, a trap at a limit: the first answer
stays). The two runs the retry compares are made here on their own: the key off (the first
motions), and the key off with the orientation weight and λ(0) times 3 on the first's misses (the
retry's motions); every q is recomputed from the final postures by the URDF's transforms written
out with scipy.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
import yaml
from conftest import CONFIGS
from iiwa_reference import benchmark_goals, reference_frames, urdf_limits
from scipy.spatial.transform import Rotation

from vanet.app.cli import main
from vanet.app.config import load_config
from vanet.app.recipes.generate_recipe import GenerateConfig
from vanet.errors import ConfigError
from vanet.generation.pose_solve import RETRY, pose_goals

READY = [0.0, 0.5, 0.0, -1.2, 0.0, 0.8, 0.0]
GOALS = [266, 545, 754]


def config(
    goals: list[list[float]], w_r: float = 0.1, retry: bool = True, lambda0: float = 100.0
) -> dict:
    """The flange alone to ``goals`` (p, log R) with solve_poses' planner and solver."""
    gen: dict = {
        "network": "exact",
        "planners": [
            {
                "kind": "pose",
                "goal": [0.0, 0.0, 0.0],  # replaced by each goal of the batch
                "orientation": {"rotvec": [0.0, 0.0, 0.0]},
                "weight": [1.0, w_r],
                "schedule": "inverse-distance",
                "min_distance": 1.0e-4,
            }
        ],
        "goals": goals,
        "solver": {"lambda0": lambda0, "tol": 1.0e-3},
    }
    if retry:
        gen["retry"] = {}  # the defaults: factor 3, 1 mm, 1°
    return {
        "name": "retry",
        "arm": str(CONFIGS / "arms" / "iiwa14_pose.yaml"),
        "points": ["end-effector"],
        "theta0": READY,
        "generation": gen,
    }


def generate(tmp, name: str, cfg: dict, capsys) -> tuple[dict, str]:
    """`vanet generate` of ``cfg``: trajectory.npz's arrays and the printed lines."""
    path = tmp / f"{name}.yaml"
    path.write_text(yaml.safe_dump(cfg))  # floats as repr: read back exactly
    capsys.readouterr()
    assert main(["generate", str(path), "--out", str(tmp / name), "--quiet"]) == 0
    return dict(np.load(tmp / name / "trajectory.npz")), capsys.readouterr().out


def q_by_fk(theta: np.ndarray, p: np.ndarray, r: np.ndarray) -> np.ndarray:
    """max(|p* − p| / 1 mm, angle(R, R*) / 1°) of final postures (b, 7), by the URDF's transforms."""
    out = []
    for t, pk, rk in zip(theta, p, r):
        poses, flange = reference_frames(t)
        turn = (
            Rotation.from_matrix(rk).inv() * Rotation.from_matrix(poses[-1][:3, :3])
        ).magnitude()
        out.append(max(np.linalg.norm(flange - pk) / 1e-3, turn / math.radians(1.0)))
    return np.array(out)


@pytest.mark.slow
def test_retry_keeps_the_better_of_two_independent_runs(iiwa_pose, tmp_path, capsys, monkeypatch):
    p_t, r_t = benchmark_goals(iiwa_pose, GOALS)
    goals, p, r, tmp = pose_goals(p_t, r_t).tolist(), p_t.numpy(), r_t.numpy(), tmp_path
    monkeypatch.setattr(
        "vanet.app.recipes.generate_spatial.pictures", lambda *a, **k: None
    )  # no 3-D GIF
    on, printed = generate(tmp, "on", config(goals), capsys)
    off, printed_off = generate(tmp, "off", config(goals, retry=False), capsys)
    q_first = q_by_fk(off["theta"][:, -1], p, r)
    miss = np.flatnonzero(q_first > 1)
    assert list(miss) == [1, 2]  # 545 and 754 (the benchmark's failures without the retry)
    # the retry's w_R and λ(0): times the factor 3, as the rule multiplies them (0.1 * 3, not 0.3)
    misses = [goals[i] for i in miss]
    strong, _ = generate(tmp, "x3", config(misses, 0.1 * 3, False, 100.0 * 3), capsys)
    q_retry = q_by_fk(strong["theta"][:, -1], p[miss], r[miss])

    # the key off: no retry and no record of one
    assert "retried" not in off and "retried" not in printed_off and "retry: " not in printed_off
    # exactly the misses are retried; q recorded = q by the URDF's FK (float64 FK: 1e-9 of q ~ 1)
    np.testing.assert_array_equal(on["retried"], q_first > 1)
    np.testing.assert_allclose(on["q_first"], q_first, rtol=0, atol=1e-9)
    np.testing.assert_allclose(on["q_retry"][miss], q_retry, rtol=0, atol=1e-9)
    assert np.isnan(on["q_retry"][0])
    # the kept answer is the better one: its q is the minimum of the two runs' q
    q_kept = q_by_fk(on["theta"][:, -1], p, r)
    best = q_first.copy()
    best[miss] = np.minimum(q_first[miss], q_retry)
    np.testing.assert_allclose(q_kept, best, rtol=0, atol=1e-9)
    np.testing.assert_array_equal(on["retry_kept"][miss], q_retry < q_first[miss])
    assert list(on["retry_kept"]) == [False, True, False]  # 545's retry kept, 754's first kept
    assert q_kept[1] <= 1 < q_first[1]  # the retry reaches 545
    # the kept motions are the two runs' own, row for row (the same goals in the same batches)
    np.testing.assert_array_equal(
        on["theta"][1, : int(on["steps"][1]) + 1], strong["theta"][0, : int(strong["steps"][0]) + 1]
    )
    for b in (0, 2):
        n = int(on["steps"][b]) + 1
        np.testing.assert_array_equal(on["theta"][b, :n], off["theta"][b, :n])
    # every kept path starts at θ(0) (through (24) and back: float64 rounding of ~1 rad) and
    # holds the URDF's limits at every step (25)
    np.testing.assert_allclose(on["theta"][:, 0], np.tile(READY, (3, 1)), rtol=0, atol=1e-12)
    lim, _ = urdf_limits()
    assert ((on["theta"] >= lim[:, 0]) & (on["theta"] <= lim[:, 1])).all()
    # the summary says which element was retried and which answer was kept
    assert "[1] retried at 3x the orientation weights" in printed
    assert "the retry's answer kept" in printed and "the first answer kept" in printed
    assert "retry: 2 of 3 retried, the retry's answer kept for 1" in printed


@pytest.mark.parametrize(
    ("override", "message"),
    [
        ("generation.retry.factor=0.5", "generation.retry.factor: must be finite and > 1, got 0.5"),
        ("generation.retry.factor=1", "generation.retry.factor: must be finite and > 1"),
        (
            "generation.retry.position_tol=0",
            "generation.retry.position_tol: must be finite and > 0",
        ),
        ("generation.retry.angle_tol=-1", "generation.retry.angle_tol: must be finite and > 0"),
        ("generation.retry.tries=2", "generation.retry.tries: unknown key"),
        ("generation.retry=true", "generation.retry: expected a mapping, got True"),
    ],
)
def test_bad_retry_values_are_one_line_config_errors(override, message):
    with pytest.raises(ConfigError, match=r"iiwa14_pose\.yaml: ") as err:
        load_config(CONFIGS / "iiwa14_pose.yaml", GenerateConfig, [override])
    assert message in str(err.value) and "\n" not in str(err.value)


@pytest.mark.parametrize(
    ("config_name", "overrides", "message"),
    [
        ("fig8a.yaml", [], "generation.retry: it turns the orientation weights: pose coordinates"),
        ("iiwa14_shelf.yaml", [], "generation.retry: not with obstacles"),
        (
            "iiwa14_pose.yaml",
            ["generation.planners.1={kind: hold, weight: [1.0, 0.1]}"],
            "generation.retry: no required point",
        ),
    ],
)
def test_retry_where_it_does_not_apply_is_refused(config_name, overrides, message):
    with pytest.raises(ConfigError) as err:
        load_config(CONFIGS / config_name, GenerateConfig, ["generation.retry={}", *overrides])
    assert message in str(err.value) and "\n" not in str(err.value)


def test_retry_with_processes_is_refused_before_any_motion(tmp_path, capsys):
    out = tmp_path / "run"
    args = ["generate", str(CONFIGS / "iiwa14_pose.yaml"), "--set", "generation.retry={}"]
    assert main([*args, "--nproc", "2", "--out", str(out)]) == 2
    err = capsys.readouterr().err.strip()
    assert err.endswith("--nproc 2: generation.retry runs in one process (drop one of them)")
    assert "\n" not in err and not out.exists()


def test_the_default_is_no_retry_and_an_empty_section_is_the_library_default():
    assert load_config(CONFIGS / "iiwa14_pose.yaml", GenerateConfig).generation.retry is None
    on = load_config(CONFIGS / "iiwa14_pose.yaml", GenerateConfig, ["generation.retry={}"])
    assert on.generation.retry == RETRY  # factor 3, 1 mm, 1° (solve_poses' default)
