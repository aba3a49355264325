"""Spatial arms through the config and the CLI: pose goals, 3-D obstacles, timed trajectories.

The runs are the ones `vanet generate` makes (configs/iiwa14_pose.yaml, configs/iiwa14_shelf.yaml);
every verdict is recomputed here from independent references: the URDF's transforms written out
with scipy (test_spatial.reference_frames), the URDF's own `<limit>` tags read with ElementTree,
dense sampling of the links' distances, the config's own numbers.
"""

from __future__ import annotations

import importlib.util
import json
import math
import xml.etree.ElementTree as ET

import numpy as np
import pytest
import torch
import yaml
from conftest import CONFIGS
from iiwa_reference import reference_frames, urdf_limits
from scipy.spatial.transform import Rotation

from vanet.app.cli import main
from vanet.app.config import load_config, parse_config
from vanet.app.recipes.generate_recipe import GenerateConfig, build, judge
from vanet.app.recipes.info_recipe import virtual_arm_set
from vanet.arms.chain import ASSETS
from vanet.errors import ConfigError
from vanet.generation.pose import pose_error
from vanet.planning.field import assess, chord_clearance
from vanet.planning.obstacles import Circle, clearance
from vanet.timing.export import read_csv, read_json
from vanet.timing.topp import TOLERANCE

POSE = CONFIGS / "iiwa14_pose.yaml"
SHELF = CONFIGS / "iiwa14_shelf.yaml"


def urdf_names() -> tuple[str, ...]:
    """The revolute joints' names in the URDF, base outwards."""
    root = ET.parse(ASSETS / "iiwa14.urdf").getroot()
    return tuple(j.get("name") for j in root.iter("joint") if j.get("type") == "revolute")


@pytest.fixture(scope="module")
def pose_run(tmp_path_factory):
    """`vanet generate configs/iiwa14_pose.yaml --out DIR --quiet`: the run directory."""
    out = tmp_path_factory.mktemp("runs") / "iiwa14_pose"
    assert main(["generate", str(POSE), "--out", str(out), "--quiet"]) == 0
    return out


@pytest.mark.slow
def test_pose_goal_from_the_cli_is_reached_with_limits_held_and_v_non_increasing(pose_run):
    raw = yaml.safe_load(POSE.read_text())
    goal = raw["generation"]["planners"][1]
    run = np.load(pose_run / "trajectory.npz")
    assert list(run["status"]) == ["converged"]
    theta = run["theta"][0]  # (T, 7)
    lim, _ = urdf_limits()
    assert ((theta >= lim[:, 0]) & (theta <= lim[:, 1])).all()  # (25) at every step
    poses, flange = reference_frames(theta[-1])
    # the 1 mm and 1°, by the URDF's transforms and the config's own quaternion
    assert np.linalg.norm(flange - np.array(goal["goal"])) <= 1e-3
    target = Rotation.from_quat(goal["orientation"]["quaternion"])
    turn = (target.inv() * Rotation.from_matrix(poses[-1][:3, :3])).magnitude()
    assert math.degrees(turn) <= 1.0
    # V (9) recomputed from the arm's FK and the pose error in base coordinates with the recorded
    # plans (targets, W, λ): each accepted step lowers it at the step's plan
    cfg = load_config(POSE, GenerateConfig)
    arm = cfg.arm.build()
    th = torch.tensor(theta)
    x = arm.points(th, cfg.virtual_points())  # (T, 2, 6)
    targets, weights, lam = (torch.tensor(run[k][0]) for k in ("targets", "weights", "lambda"))
    d = th[0] - th
    for i in range(int(run["steps"][0])):
        now, nxt = (pose_error(x[j], targets[i]) for j in (i, i + 1))
        v_now = (lam[i] * 0.5 * (weights[i] * now**2).sum(-1)).sum() + 0.5 * d[i] @ d[i]
        v_next = (lam[i + 1] * 0.5 * (weights[i] * nxt**2).sum(-1)).sum() + 0.5 * d[i + 1] @ d[
            i + 1
        ]
        assert v_next <= v_now
    for name in ("stick_figure.png", "motion.gif", "curves.png"):
        assert (pose_run / name).stat().st_size > 0


def test_timed_trajectory_from_config_holds_the_limits_and_passes_the_path(pose_run):
    run = np.load(pose_run / "trajectory.npz")
    t, pos, vel, acc = (run[k] for k in ("t", "theta_t", "dtheta_t", "ddtheta_t"))
    lim, vmax = urdf_limits()
    amax = yaml.safe_load(POSE.read_text())["timing"]["acceleration"]
    assert t[0] == 0 and (np.diff(t) > 0).all()
    # at every sample, up to TOPP-RA's LP tolerance (vanet.timing.topp.TOLERANCE, relative)
    assert (np.abs(vel) <= vmax * (1 + TOLERANCE)).all()
    assert (np.abs(acc) <= amax * (1 + TOLERANCE)).all()
    assert ((pos >= lim[:, 0]) & (pos <= lim[:, 1])).all()
    assert np.abs(vel[[0, -1]]).max() == 0.0  # from rest to rest: σ̇ = 0 at both ends
    # the grid points that are knots are the generated rows (the spline interpolates them)
    knots, rows = run["timing_knots"], run["timing_rows"]
    assert len(knots) >= 2 and rows[-1] == int(run["steps"][0])
    np.testing.assert_allclose(pos[knots], run["theta"][0][rows], rtol=0, atol=1e-12)
    # the files a robot stack reads hold the same samples
    for back in (
        read_json(pose_run / "joint_trajectory.json"),
        read_csv(pose_run / "joint_trajectory.csv"),
    ):
        assert back.joint_names == urdf_names()
        np.testing.assert_allclose(back.t, t, rtol=0, atol=1e-9)  # JSON rounds to the ns
        for mine, theirs in ((pos, back.position), (vel, back.velocity), (acc, back.acceleration)):
            np.testing.assert_allclose(theirs, mine, rtol=0, atol=0)
    doc = json.loads((pose_run / "joint_trajectory.json").read_text())
    assert set(doc["points"][0]) == {
        "positions",
        "velocities",
        "accelerations",
        "effort",
        "time_from_start",
    }


@pytest.fixture(scope="module")
def shelf():
    """The shelf scene generated (as `vanet generate` does) and judged."""
    cfg = load_config(SHELF, GenerateConfig)
    gen, theta0 = build(cfg)
    traj = gen.run(theta0)
    return cfg, traj, judge(cfg, traj)


def test_shelf_reaches_the_pose_and_no_posture_between_the_steps_touches_the_shelf(shelf):
    cfg, traj, verdict = shelf
    assert verdict.outcome[0].value == "reached"
    arm = cfg.arm.build()
    # dense check: 16 postures on every chord between recorded steps, exact link distances
    theta = traj.theta[0]
    t = torch.linspace(0, 1, 17, dtype=torch.float64)[:-1, None, None]
    chords = (theta[:-1] + t * (theta[1:] - theta[:-1])).reshape(-1, 7)
    dense = clearance(arm.joint_positions(chords), cfg.generation.obstacles, 0.06)
    assert float(dense.min()) > 0
    # the certified bound never exceeds what the samples see (it is a lower bound)
    per_chord = dense.reshape(16, -1).amin(0)
    assert (verdict.between[0] <= per_chord + 1e-12).all()  # rounding of the same distances
    # the pose within 1 mm and 1°, by the URDF's transforms and the config's rpy
    planner = yaml.safe_load(SHELF.read_text())["generation"]["planners"][-1]
    poses, flange = reference_frames(theta[-1].numpy())
    assert np.linalg.norm(flange - np.array(planner["goal"])) <= 1e-3
    rpy = [0.0, math.pi / 2, 0.0]  # the config's orientation, (0, pi/2, 0)
    turn = Rotation.from_euler("xyz", rpy).inv() * Rotation.from_matrix(poses[-1][:3, :3])
    assert math.degrees(turn.magnitude()) <= 1.0


def test_chord_clearance_finds_a_collision_between_two_clear_rows():
    """A planar two-link arm sweeps its tip through a small disc between two clear postures."""
    from vanet.arms import Link, PlanarArm

    arm = PlanarArm([Link(1.0), Link(1.0)])
    disc = [Circle((0.0, 2.0), 0.05)]  # on the stretched arm's path at θ1 = π/2
    theta = torch.tensor([[[1.2, 0.0], [1.9, 0.0]]], dtype=torch.float64)  # both rows clear
    reach = torch.tensor([2.0, 1.0], dtype=torch.float64)  # ρ_j = Σ_{k>=j} l_k
    rows = clearance(arm.joint_positions(theta[0]), disc)
    assert (rows > 0).all()
    between = chord_clearance(theta, arm.joint_positions, reach, disc)
    assert float(between[0, 0]) <= 0
    joints = arm.joint_positions(theta[0])[None]
    verdict = assess(joints, torch.tensor([[0.0, 1.0]]), disc, [2.0, 0.0], between=between)
    assert verdict.outcome[0].value == "collision"


@pytest.mark.slow
def test_random_pose_goals_are_reachable_poses_and_converged_elements_reach_them():
    cfg = load_config(
        POSE, GenerateConfig, ["generation.random_goals=2", "generation.seed=5", "timing=null"]
    )
    gen, theta0 = build(cfg)
    traj = gen.run(theta0)
    arm = cfg.arm.build()
    goals = traj.targets[:, 0, 1]  # the flange's targets: the batch's poses
    lo, hi = arm.limits().unbind(-1)
    rng = torch.Generator().manual_seed(5)  # the postures behind the goals, within the limits
    drawn = lo + torch.rand(2, 7, generator=rng, dtype=torch.float64) * (hi - lo)
    torch.testing.assert_close(goals, arm.points(drawn, [cfg.virtual_points()[-1]])[:, 0])
    for b, st in enumerate(traj.status):
        if st.value == "converged":
            e = pose_error(arm.points(traj.theta[b, -1:], [cfg.virtual_points()[-1]])[0], goals[b])
            assert float(e[0, :3].norm()) <= 1e-3 and math.degrees(float(e[0, 3:].norm())) <= 1.0


def test_info_counts_the_coordinates_the_planners_weight():
    report = virtual_arm_set(load_config(POSE, GenerateConfig)).analyse(
        load_config(POSE, GenerateConfig).initial_posture()
    )
    assert (report.rows, report.case.value) == (3 + 6, "over-constrained")  # elbow xyz + pose
    shelf_rows = virtual_arm_set(load_config(SHELF, GenerateConfig)).analyse(
        load_config(SHELF, GenerateConfig).initial_posture()
    )
    assert shelf_rows.rows == 3 + 3 + 6


BAD = [
    ("generation.planners.1.orientation={rpy: [0, 0]}", r"orientation\.rpy: expected 3 items"),
    (
        "generation.planners.1.orientation={rpy: [0, 0, 0], rotvec: [0, 0, 1]}",
        "orientation: give exactly one of rpy, quaternion, rotvec",
    ),
    ("generation.planners.1.orientation={quaternion: [0, 0, 0, 2]}", "unit norm, got .q. = 2"),
    (
        "generation.planners.1.orientation={rotvec: [0, .nan, 0]}",
        r"rotvec\[1\]: must be a finite number",
    ),
    ("generation.planners.1.weight=1.0", r"planners\[1\]\.weight: on pose coordinates give"),
    ("generation.planners.1.weight=[1, 2, 3]", r"planners\[1\]\.weight: on pose coordinates"),
    ("generation.planners.1.kind=goal", "takes no orientation .a pose goal is kind: pose."),
    (
        "generation.planners.1={kind: goal, goal: [0.6, 0.3, 0.4, 0, 0, 0], weight: [1, 0.1]}",
        "kind: 'goal' on pose coordinates .* use kind: pose",
    ),
    ("generation.planners.1.goal=[0.1, 0.2]", r"goal: expected 3 \(the position\) coordinates"),
    ("generation.planners.1.goal=null", "pose planner without a goal has zero position weights"),
    (
        "generation.planners.0={kind: potential-field, weight: [0.1, 0.1]}",
        "without an orientation has zero orientation",
    ),
    ("generation.planners.0.orientation={rpy: [0, 0, 0]}", "a 'hold' planner takes no orientation"),
    ("generation.network=runs/x/checkpoint.pt", "pose coordinates use the exact kinematics"),
    ("generation.goals=[[0.1, 0.2, 0.3]]", r"goals\[0\]: expected 6 values \(x, y, z"),
    (
        "generation.obstacles=[{type: circle, center: [0, 0], radius: 1}]",
        "does not fit this spatial",
    ),
    ("generation.obstacles=[{type: sphere, center: [0, 0, 0], radius: -1}]", "radius: must be > 0"),
    ("generation.link_radius=-0.1", "link_radius: must be finite and >= 0"),
    ("generation.link_radius=[0.1, 0.2]", "link_radius: expected 1 or 7 values"),
    ("timing.acceleration=0", r"timing\.acceleration: limits must be finite and > 0"),
    ("timing.velocity=[1, 2]", r"timing\.velocity: expected 1 or 7 values"),
    ("timing.subdivide=0", r"timing\.subdivide: must be in \[1, 1000\]"),
    ("timing.dt=-1", r"timing\.dt: must be > 0"),
    ("timing.margin=1", r"timing\.margin: must be in \[0, 1\)"),
    ("timing={subdivide: 4}", r"timing\.acceleration: missing required key"),
    ("generation.random_goals=4", "timing: a timed trajectory is of one motion"),
]


@pytest.mark.parametrize(("override", "message"), BAD)
def test_bad_pose_obstacle_and_timing_values_are_one_line_errors(override, message):
    with pytest.raises(ConfigError, match=message) as info:
        load_config(POSE, GenerateConfig, [override])
    text = str(info.value)
    assert text.startswith(str(POSE)) and "\n" not in text


def test_pose_planners_need_pose_coordinates():
    with pytest.raises(ConfigError, match=r"planners\[1\]\.kind: 'pose' needs pose task coord"):
        load_config(
            CONFIGS / "iiwa14_generate.yaml", GenerateConfig, ["generation.planners.1.kind=pose"]
        )


def test_planar_arms_refuse_3d_obstacles_and_need_velocity_limits_for_timing():
    with pytest.raises(ConfigError, match=r"obstacles\[0\]: a 'sphere' obstacle does not fit"):
        load_config(
            CONFIGS / "fig10a.yaml",
            GenerateConfig,
            ["generation.obstacles=[{type: sphere, center: [0, 0, 0], radius: 0.1}]"],
        )
    with pytest.raises(ConfigError, match=r"timing\.velocity: .* give timing\.velocity"):
        load_config(CONFIGS / "fig8a.yaml", GenerateConfig, ["timing={acceleration: 1.0}"])
    cfg = load_config(
        CONFIGS / "fig8a.yaml", GenerateConfig, ["timing={acceleration: 1.0, velocity: 2.0}"]
    )
    assert cfg.timing is not None


def test_timing_without_toppra_is_refused_before_generation(monkeypatch):
    find = importlib.util.find_spec
    monkeypatch.setattr(
        importlib.util, "find_spec", lambda name, *a: None if name == "toppra" else find(name, *a)
    )
    with pytest.raises(ConfigError, match=r"timing: .*pip install 'vanet\[timing\]'"):
        load_config(POSE, GenerateConfig)


def test_cli_reports_a_bad_orientation_in_one_line(capsys, tmp_path):
    bad = "generation.planners.1.orientation={rpy: [1]}"
    code = main(["generate", str(POSE), "--set", bad, "--out", str(tmp_path / "run")])
    err = capsys.readouterr().err.strip()
    assert code == 2 and "\n" not in err and "orientation.rpy: expected 3 items" in err


def test_config_parses_each_orientation_form_to_the_same_target():
    forms = [
        {"rpy": [0.3, -0.4, 1.1]},
        {"quaternion": list(Rotation.from_euler("xyz", [0.3, -0.4, 1.1]).as_quat())},
        {"rotvec": list(Rotation.from_euler("xyz", [0.3, -0.4, 1.1]).as_rotvec())},
    ]
    from vanet.planning.planners import PlannerConfig, build_planner

    targets = []
    for form in forms:
        data = {"kind": "pose", "goal": [0.5, 0, 0.5], "orientation": form, "weight": [1, 0.1]}
        targets.append(build_planner(parse_config(data, PlannerConfig), 6).goal)
    want = Rotation.from_euler("xyz", [0.3, -0.4, 1.1]).as_rotvec()  # URDF rpy = extrinsic xyz
    for got in targets:
        np.testing.assert_allclose(got[3:].numpy(), want, rtol=0, atol=1e-12)
