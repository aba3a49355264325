"""Timed trajectories of generated paths (toppra) and their JointTrajectory JSON / CSV files."""

from __future__ import annotations

import json
import math
import xml.etree.ElementTree as ET

import numpy as np
import pytest
import torch

from vanet.arms.chain import ASSETS, ChainArm
from vanet.arms.virtual import VirtualPoint
from vanet.generation import Generator, SolverConfig, Status
from vanet.networks import ExactNetwork
from vanet.planning.fixed_targets import GoalPlanner
from vanet.timing.export import (
    ExportError,
    joint_trajectory,
    read_csv,
    read_json,
    write_csv,
    write_json,
)
from vanet.timing.topp import TOLERANCE, TimingError, time_parameterise

F64 = torch.float64
ACCELERATION = 2.0  # [rad/s²] for every joint (URDFs carry no acceleration limits)


@pytest.fixture(scope="module")
def iiwa() -> ChainArm:
    return ChainArm.from_urdf("iiwa14.urdf", planar=False)


@pytest.fixture(scope="module")
def generated(iiwa) -> np.ndarray:
    """A generated path of the iiwa's flange to a position goal (B = 1), (T, 7) [rad]."""
    theta0 = torch.tensor([[0.0, 0.5, 0.0, -1.2, 0.0, 0.8, 0.0]], dtype=F64)
    goal = iiwa.points(
        torch.tensor([[0.8, 0.9, -0.5, -1.0, 0.6, 1.1, 0.4]], dtype=F64), [VirtualPoint(7)]
    )
    net = ExactNetwork(iiwa, [VirtualPoint(7)])
    planner = GoalPlanner(goal[:, 0], schedule="inverse-distance")
    solver = SolverConfig(tol=1e-3, lambda0=100.0)
    traj = Generator.from_network(net, [planner], iiwa.limits(), solver).run(theta0)
    assert traj.status == (Status.CONVERGED,)
    return traj.theta[0].numpy()


def test_velocity_limits_come_from_the_urdf(iiwa):
    root = ET.parse(ASSETS / "iiwa14.urdf").getroot()
    urdf = [
        float(j.find("limit").get("velocity"))
        for j in root.iter("joint")
        if j.get("type") == "revolute"
    ]
    vel = iiwa.velocity_limits()
    torch.testing.assert_close(vel[:, 1], torch.tensor(urdf, dtype=F64), rtol=0, atol=1e-12)
    torch.testing.assert_close(vel[:, 0], -vel[:, 1], rtol=0, atol=0)
    assert iiwa.joint_names == tuple(f"joint{j}" for j in range(1, 8))


def rest_to_rest_bound(distance: np.ndarray, v: np.ndarray, a: np.ndarray) -> float:
    """The least time any trajectory needs to move each joint by |distance| from rest to rest
    under |θ̇| <= v, |θ̈| <= a (bang-coast-bang, or bang-bang when v is never reached) [s]."""
    d = np.abs(distance)
    coast = d > v * v / a
    return float(np.where(coast, d / v + v / a, 2 * np.sqrt(d / a)).max())


def test_timed_path_holds_the_limits_at_every_sample_and_passes_every_row(iiwa, generated):
    vel = iiwa.velocity_limits()
    timed = time_parameterise(generated, vel, ACCELERATION, iiwa.limits(), iiwa.joint_names)
    v_peak, a_peak = timed.peaks(vel, ACCELERATION)
    assert (v_peak <= 1 + TOLERANCE).all() and (
        a_peak <= 1 + TOLERANCE
    ).all()  # toppra's LP tolerance
    assert max(v_peak.max(), a_peak.max()) > 0.99  # time-optimal: some limit is active
    # the knots' samples are the generated rows: the spline interpolates them (rounding)
    np.testing.assert_allclose(
        timed.position[timed.knots], generated[timed.rows], rtol=0, atol=1e-12
    )
    assert timed.rows[0] == 0 and timed.rows[-1] == len(generated) - 1
    assert (np.diff(timed.t) > 0).all() and timed.t[0] == 0
    assert np.abs(timed.velocity[[0, -1]]).max() < 1e-9  # from rest to rest
    lo, hi = iiwa.limits().numpy().T
    assert ((timed.position >= lo) & (timed.position <= hi)).all()
    # physics: no trajectory under these limits is faster than each joint's rest-to-rest bound
    bound = rest_to_rest_bound(
        generated[-1] - generated[0], vel[:, 1].numpy(), np.full(7, ACCELERATION)
    )
    assert timed.duration >= bound


def test_uniform_clock_holds_the_limits_at_every_sample(iiwa, generated):
    vel = iiwa.velocity_limits()
    timed = time_parameterise(generated, vel, ACCELERATION, iiwa.limits(), dt=0.01, margin=0.05)
    np.testing.assert_allclose(np.diff(timed.t)[:-1], 0.01, rtol=0, atol=1e-12)  # the clock
    v_peak, a_peak = timed.peaks(vel, ACCELERATION)
    assert (v_peak <= 1 + TOLERANCE).all() and (a_peak <= 1 + TOLERANCE).all()
    np.testing.assert_allclose(timed.position[[0, -1]], generated[[0, -1]], rtol=0, atol=1e-12)
    assert len(timed.knots) == 0


def test_mid_interval_excess_is_refused_not_hidden(iiwa, generated):
    """Without a margin the uniform clock sees TOPP-RA's mid-interval excess: an error names it."""
    vel = iiwa.velocity_limits()
    with pytest.raises(TimingError, match=r"acceleration of joint\d reaches 1\.\d+ x its limit"):
        time_parameterise(generated, vel, ACCELERATION, dt=0.002, margin=0.0, subdivide=2)


def test_spline_overshoot_beyond_a_joint_limit_is_refused():
    path = np.array([[0.0], [0.7], [1.0], [0.6]])  # touches the limit 1.0 at a knot
    with pytest.raises(TimingError, match="position of joint1 leaves its limits"):
        time_parameterise(path, 1.0, 1.0, position_limits=[[-1.0, 1.0]])


def test_bad_input_is_refused_and_a_still_path_is_one_sample():
    with pytest.raises(
        TimingError, match=r"velocity limits: expected a value, 2 values or \(2, 2\)"
    ):
        time_parameterise(np.zeros((3, 2)), [1.0, 1.0, 1.0], 1.0)
    with pytest.raises(TimingError, match="acceleration limits: need finite min < 0 < max"):
        time_parameterise(np.zeros((3, 2)), 1.0, [[-1.0, 1.0], [0.5, 1.0]])
    with pytest.raises(TimingError, match="path: expected a finite"):
        time_parameterise(np.array([[0.0, math.nan]]), 1.0, 1.0)
    still = time_parameterise(np.ones((4, 2)), 1.0, 1.0)
    assert still.duration == 0.0 and still.position.shape == (1, 2)


def test_joint_trajectory_json_and_csv_round_trip(iiwa, generated, tmp_path):
    timed = time_parameterise(
        generated, iiwa.velocity_limits(), ACCELERATION, joint_names=iiwa.joint_names
    )
    msg = joint_trajectory(timed)
    assert msg["joint_names"] == list(iiwa.joint_names) and len(msg["points"]) == len(timed.t)
    point = msg["points"][-1]
    assert set(point) == {"positions", "velocities", "accelerations", "effort", "time_from_start"}
    stamp = point["time_from_start"]
    assert stamp["sec"] + 1e-9 * stamp["nanosec"] == pytest.approx(timed.duration, abs=5e-10)
    back = read_json(write_json(tmp_path / "trajectory.json", timed))
    assert json.loads((tmp_path / "trajectory.json").read_text()) == msg
    for a, b in (
        (back.position, timed.position),
        (back.velocity, timed.velocity),
        (back.acceleration, timed.acceleration),
    ):
        np.testing.assert_array_equal(a, b)  # every digit written
    np.testing.assert_allclose(back.t, timed.t, rtol=0, atol=5e-10)  # Duration: nanoseconds
    again = read_csv(write_csv(tmp_path / "trajectory.csv", timed))
    assert again.joint_names == timed.joint_names
    for a, b in (
        (again.t, timed.t),
        (again.position, timed.position),
        (again.acceleration, timed.acceleration),
    ):
        np.testing.assert_array_equal(a, b)  # repr of every float
    (tmp_path / "bad.csv").write_text("time_from_start,a.position\n0.0,1.0\n")
    with pytest.raises(ExportError, match="bad.csv: expected the columns"):
        read_csv(tmp_path / "bad.csv")
    (tmp_path / "bad.json").write_text('{"joint_names": ["a"]}')
    with pytest.raises(ExportError, match="bad.json: not a JointTrajectory JSON"):
        read_json(tmp_path / "bad.json")


def test_an_excess_within_toppras_own_disagreement_slows_the_law_and_a_larger_one_does_not():
    from vanet.timing.topp import _dilation

    lim = np.array([[-2.0, 2.0], [-1.0, 3.0]])  # (m, 2) acceleration limits [rad/s²]
    inside = np.array([[1.5, -0.5], [-2.0, 3.0]])
    assert _dilation(inside, lim, np.zeros_like(inside)) == 1.0
    over = np.array([[2.0 + 4e-6, 0.1], [-1.0 - 1e-6, 2.9]])  # both sides of two joints
    slack = np.full_like(over, 1e-5)  # what TOPP-RA's σ̇²/σ̈ disagreement explains
    kappa = _dilation(over, lim, slack)
    side = np.where(over >= 0, lim[:, 1], -lim[:, 0])
    assert 1 < kappa < 1 + 2e-6  # the least slow-down: κ² = the largest ratio, 1 + 2e-6
    assert (np.abs(over) / kappa**2 <= side * (1 + 1e-15)).all()
    # an excess beyond what the disagreement (and TOPP-RA's tolerance) explains is not hidden
    assert _dilation(over, lim, np.full_like(over, 1e-7)) == 1.0
