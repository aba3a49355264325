"""Timed trajectories: a generated path θ(s) in time under joint limits, and files a robot reads.

:mod:`~vanet.timing.topp` (TOPP-RA, extra ``[timing]``) and :mod:`~vanet.timing.export` (a ROS
``JointTrajectory`` as JSON, and CSV).
"""

from vanet.timing.export import ExportError, read_csv, read_json, write_csv, write_json
from vanet.timing.topp import TimedTrajectory, TimingError, time_parameterise

__all__ = [
    "ExportError",
    "TimedTrajectory",
    "TimingError",
    "read_csv",
    "read_json",
    "time_parameterise",
    "write_csv",
    "write_json",
]
