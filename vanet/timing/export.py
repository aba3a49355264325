"""Timed trajectories to files a robot stack reads: JSON shaped as a ROS ``JointTrajectory``, CSV.

JSON (the fields of ROS 2's ``trajectory_msgs/msg/JointTrajectory``)::

    {"header": {"frame_id": ""},
     "joint_names": ["joint1", ...],
     "points": [{"positions": [...], "velocities": [...], "accelerations": [...], "effort": [],
                 "time_from_start": {"sec": 0, "nanosec": 0}}, ...]}

``time_from_start`` is a ``builtin_interfaces/Duration``, so times are rounded to the nanosecond;
positions, velocities and accelerations are written with every digit (a lossless round trip).

CSV: one row per sample, columns ``time_from_start`` [s], then ``<joint>.position`` [rad],
``<joint>.velocity`` [rad/s] and ``<joint>.acceleration`` [rad/s²] for every joint.
"""

from __future__ import annotations

import csv
import json
from pathlib import Path

import numpy as np

from vanet.errors import VanetError
from vanet.timing.topp import TimedTrajectory

_FIELDS = ("position", "velocity", "acceleration")
_PLURAL = ("positions", "velocities", "accelerations")  # the message's field names


class ExportError(VanetError):
    """A trajectory file cannot be read back (missing fields, ragged rows, not a number)."""


def _duration(t: float) -> dict[str, int]:
    ns = round(t * 1e9)
    return {"sec": ns // 1_000_000_000, "nanosec": ns % 1_000_000_000}


def joint_trajectory(traj: TimedTrajectory) -> dict:
    """The trajectory as a ROS ``JointTrajectory`` message (a dict of plain Python values)."""
    points = [
        {
            **{f: getattr(traj, one)[i].tolist() for f, one in zip(_PLURAL, _FIELDS)},
            "effort": [],
            "time_from_start": _duration(float(traj.t[i])),
        }
        for i in range(len(traj.t))
    ]
    return {"header": {"frame_id": ""}, "joint_names": list(traj.joint_names), "points": points}


def _from_arrays(names, t, pos, vel, acc, source: str) -> TimedTrajectory:
    arrays = [np.asarray(a, dtype=float) for a in (pos, vel, acc)]
    m = len(names)
    if any(a.ndim != 2 or a.shape != (len(t), m) for a in arrays) or not len(t):
        raise ExportError(f"{source}: every sample needs {m} positions, velocities, accelerations")
    none = np.zeros(0, dtype=int)
    pos_a, vel_a, acc_a = arrays
    return TimedTrajectory(
        tuple(names), np.asarray(t, dtype=float), pos_a, vel_a, acc_a, none, none
    )


def write_json(path: str | Path, traj: TimedTrajectory) -> Path:
    """Write the ``JointTrajectory`` JSON; returns the path."""
    path = Path(path)
    path.write_text(json.dumps(joint_trajectory(traj), indent=1) + "\n")
    return path


def read_json(path: str | Path) -> TimedTrajectory:
    """Read a ``JointTrajectory`` JSON back (times at nanosecond resolution)."""
    path = Path(path)
    try:
        msg = json.loads(path.read_text())
        names = msg["joint_names"]
        pts = msg["points"]
        t = [p["time_from_start"]["sec"] + 1e-9 * p["time_from_start"]["nanosec"] for p in pts]
        cols = [[p[f] for p in pts] for f in _PLURAL]
    except (OSError, ValueError, KeyError, TypeError) as exc:
        raise ExportError(f"{path}: not a JointTrajectory JSON ({exc})") from exc
    return _from_arrays(names, t, cols[0], cols[1], cols[2], str(path))


def write_csv(path: str | Path, traj: TimedTrajectory) -> Path:
    """Write one row per sample (``repr`` of every float: lossless); returns the path."""
    path = Path(path)
    header = ["time_from_start"] + [f"{n}.{f}" for f in _FIELDS for n in traj.joint_names]
    data = np.concatenate((traj.t[:, None], traj.position, traj.velocity, traj.acceleration), 1)
    with path.open("w", newline="") as fh:
        out = csv.writer(fh)
        out.writerow(header)
        out.writerows([repr(float(v)) for v in row] for row in data)
    return path


def read_csv(path: str | Path) -> TimedTrajectory:
    """Read a CSV written by :func:`write_csv` back."""
    path = Path(path)
    try:
        with path.open(newline="") as fh:
            rows = list(csv.reader(fh))
        header, body = rows[0], np.array([[float(v) for v in row] for row in rows[1:]])
    except (OSError, IndexError, ValueError) as exc:
        raise ExportError(f"{path}: not a trajectory CSV ({exc})") from exc
    m = (len(header) - 1) // 3
    names = [h.rsplit(".", 1)[0] for h in header[1 : 1 + m]]
    expected = ["time_from_start"] + [f"{n}.{f}" for f in _FIELDS for n in names]
    if header != expected or body.ndim != 2 or body.shape[1] != len(header):
        raise ExportError(f"{path}: expected the columns {', '.join(expected)}")
    pos, vel, acc = np.split(body[:, 1:], 3, axis=1)
    return _from_arrays(names, body[:, 0], pos, vel, acc, str(path))
