"""Where a generation run ends (vanet.generation.stop_rule): the flow's rest, or the early stop."""

from __future__ import annotations

import hashlib
import math

import numpy as np
import pytest
import torch
from conftest import CONFIGS
from generation_cases import (
    EE,
    NINE,
    THETA0,
    assert_v_monotone_and_limits,
    generate,
    goal_planner,
)

from vanet.app.cli import main
from vanet.app.config import load_config
from vanet.app.recipes.generate_recipe import GenerateConfig, build
from vanet.errors import ConfigError
from vanet.generation import FIELDS, SolverConfig, Status
from vanet.generation.stop_rule import CONVERGED, LIMIT, STATIONARY, TRAP, verdict
from vanet.planning.planners import BasePlanner, HoldPlanner


def run_config(name: str, stop: str):
    cfg = load_config(CONFIGS / f"{name}.yaml", GenerateConfig, [f"generation.solver.stop={stop}"])
    gen, theta0 = build(cfg)
    return cfg.arm.build(), cfg.virtual_points(), gen.run(theta0)


def digest(traj) -> str:
    """SHA-256 of every recorded row (the fields in name order, float64 bytes)."""
    h = hashlib.sha256()
    for name in sorted(traj.data):
        h.update(traj.data[name].contiguous().numpy().tobytes())
    return h.hexdigest()


def arrival_from_rows(traj, tol: float, required) -> float:
    """The first s at which every required point's recorded error is within ``tol`` (nan: never)."""
    err = (traj.data["targets"] - traj.data["points"]).norm(dim=-1)[:, required]  # (R, k)
    hit = (err <= tol).all(-1).nonzero()
    return float(traj.data["s"][hit[0, 0]]) if len(hit) else math.nan


# -- the early stop: today's runs, bitwise ----------------------------------------------------

#: SHA-256 of every row of the shipped configs' runs by the rule of earlier versions (main at
#: 1c47b2b, before ``solver.stop`` existed), on this project's machine (float64, MKL).
EARLY = {
    "fig8a": "de5804a4cc2f",
    "fig8b": "971fd8b6f890",
    "fig8c": "79b1cb6c9718",
    "fig8d": "a650f1b5eac9",
    "fig9": "1582edf55566",
}


@pytest.mark.slow
@pytest.mark.parametrize("name", sorted(EARLY))
def test_the_early_stop_gives_the_earlier_versions_trajectories_bitwise(name):
    arm, points, goal = run_config(name, "goal")
    assert digest(goal).startswith(EARLY[name])
    assert goal.status == (Status.CONVERGED,)
    # ... and it is the run to rest cut at its arrival: the same rows, bit for bit, up to there.
    rest = run_config(name, "rest")[2]
    rows = int(goal.counts[0])
    for field in FIELDS:
        assert torch.equal(rest.data[field][:rows], goal.data[field]), field
    assert float(goal.arrival[0]) == float(goal.data["s"][-1]) == float(rest.arrival[0])
    assert int(rest.steps[0]) >= int(goal.steps[0])


# -- the run to rest ---------------------------------------------------------------------------


@pytest.mark.slow
@pytest.mark.parametrize("name", ["fig8c", "fig8d"])
def test_over_constrained_runs_go_on_to_the_flows_rest_with_v_non_increasing(name):
    arm, points, traj = run_config(name, "rest")
    goal = run_config(name, "goal")[2]
    # At rest: A → ∞ (the scale-free test of Flow.at_rest: Â > trap_gain 1e12 means A is at least
    # 1e12 / ((r̄/2)² (|ΔᵀΛ| + |d|)²) here; any A above 1e4 is far from the A ≈ 0.05 of a moving
    # flow, Sec. III-A: A "goes to infinity" at the end) with the end-effector at G.
    assert traj.status == (Status.CONVERGED,)
    assert float(traj.A[0, -1]) > 1e4 > 1e3 * float(goal.A[0, -1])
    assert float(traj.error[0, -1]) <= SolverConfig().tol
    assert int(traj.steps[0]) > int(goal.steps[0])
    assert_v_monotone_and_limits(arm, points, traj)
    # The preferences went on pulling after the arrival: the posture moved on by more than the
    # report's smallest visible turn (0.05 rad, vanet.app.reproduce.thresholds.TURN).
    assert float((traj.theta[0, -1] - goal.theta[0, -1]).abs().max()) > 0.05


@pytest.mark.slow
def test_fig8d_at_rest_winds_nearer_the_base_than_at_its_first_arrival():
    arm, points, rest = run_config("fig8d", "rest")
    first = run_config("fig8d", "goal")[2]
    near = rest.points[0, -1, 2:9].norm(dim=-1)
    before = first.points[0, -1, 2:9].norm(dim=-1)
    # Every virtual point beyond link 1 nearer the base than at the arrival by more than the
    # report's 1 mm (thresholds.MOVE): the base pull kept acting.
    assert (near < before - 1e-3).all()


def test_the_arrival_is_the_first_row_with_every_required_point_within_tol(planar5):
    hold = [HoldPlanner(weight=0.1) for _ in NINE]
    traj = generate(planar5, [*NINE, EE], [*hold, goal_planner()])
    tol = SolverConfig().tol
    assert float(traj.arrival[0]) == arrival_from_rows(traj, tol, [9])
    assert float(traj.arrival[0]) < float(traj.s[0, -1])


def test_a_goal_out_of_reach_never_arrives(planar5):
    traj = generate(planar5, [EE], [goal_planner((3.0, 4.0))])
    assert traj.status == (Status.STATIONARY,)
    assert math.isnan(float(traj.arrival[0]))


@pytest.mark.slow
@pytest.mark.parametrize("stop", ["rest", "goal"])
def test_batched_equals_looped_with_either_stop_rule(planar5, stop):
    """Preferences (base pulls) keep some elements moving after their arrival, another never
    arrives: every element ends as it ends alone."""
    goals = torch.tensor([[-0.2, 0.6], [0.6, 0.9], [3.0, 4.0]], dtype=torch.float64)
    theta0 = THETA0 + 0.1 * torch.arange(3, dtype=torch.float64)[:, None]
    points = [*NINE[3:], EE]

    def planners(goal):
        return [BasePlanner(weight=0.1) for _ in points[:-1]] + [goal_planner(goal)]

    batch = generate(planar5, points, planners(goals), theta0, stop=stop)
    for b in range(3):
        one = generate(planar5, points, planners(tuple(goals[b].tolist())), theta0[b], stop=stop)
        mine = batch.element(b)
        assert mine.status == one.status and torch.equal(mine.steps, one.steps)
        # Up to the arrival the same operations per element; the sums over seven subsystems may
        # round differently in a batch (a few ulp: 4e-15 seen). After it, the approach to the
        # singular end A → ∞ amplifies that rounding (5e-10 rad at the end of element 1), so
        # there the discrete outcome (status, steps) is what must agree.
        torch.testing.assert_close(mine.arrival, one.arrival, rtol=1e-12, atol=0, equal_nan=True)
        s = one.data["s"]
        arrived = int(torch.searchsorted(s, one.arrival)) + 1 if one.arrival.isfinite() else len(s)
        for field in ("theta", "lam"):
            torch.testing.assert_close(
                mine.data[field][:arrived], one.data[field][:arrived], rtol=0, atol=1e-12
            )


@pytest.mark.slow
def test_the_stop_rule_is_checked_and_written(planar5, tmp_path):
    with pytest.raises(ConfigError, match="solver.stop: must be one of rest, goal, got 'never'"):
        generate(planar5, [EE], [goal_planner()], stop="never")
    out = tmp_path / "run"
    assert main(["generate", str(CONFIGS / "fig8c.yaml"), "--quiet", "--out", str(out)]) == 0
    data = np.load(out / "trajectory.npz")
    assert data["arrival"].shape == (1,) and 0 < float(data["arrival"][0]) < float(data["s"][0, -1])


# -- the verdict as a pure function -------------------------------------------------------------


def _verdict(stop, error, *, at_rest=False, blocked=False, delta=1.0, steps=5):
    one = lambda v, dtype=torch.float64: torch.tensor([v], dtype=dtype)  # noqa: E731
    return verdict(
        torch.tensor([error], dtype=torch.float64),
        torch.tensor([False, True]),
        one(delta), one(1.0), one(at_rest, torch.bool), one(blocked, torch.bool),
        one(steps, torch.long), one(0.01), one(0.5),
        stop=stop, tol=1e-4, stationary_tol=1e-6, min_step=1e-12, eta=1.0, max_steps=10,
    )  # fmt: skip


def test_the_verdict_in_each_case():
    # The required point (index 0) arrived, the preference (index 1) did not.
    assert _verdict("goal", [1e-5, 0.3]) == (torch.tensor([CONVERGED]), torch.tensor([True]))
    assert _verdict("rest", [1e-5, 0.3])[0] == -1  # goes on: the preference still pulls
    assert _verdict("rest", [1e-5, 5e-5])[0] == CONVERGED  # every point there: Σ E → 0
    assert _verdict("rest", [1e-5, 0.3], at_rest=True)[0] == CONVERGED  # A → ∞ at the target
    assert _verdict("rest", [0.2, 0.3], at_rest=True)[0] == STATIONARY
    assert _verdict("rest", [0.2, 0.3], at_rest=True, blocked=True)[0] == TRAP
    assert _verdict("rest", [0.2, 0.3], delta=1e-9)[0] == STATIONARY  # δ ≈ 0 against Σ E
    assert _verdict("rest", [1e-5, 0.3], steps=10)[0] == LIMIT  # the cap before the rest
    assert _verdict("rest", [1e-5, 0.3], steps=10)[1] == torch.tensor([True])
