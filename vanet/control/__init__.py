"""Distributed PTP control on the arm's dynamics (Sec. IV, eqs. (31)-(43)).

- :mod:`vanet.control.law`: each subsystem's torque from its own virtual arm (32)-(33), the common
  multiplier μ = γ(q) (40)-(42) and the closed loop with its energy H (31), (34)-(39).
- :mod:`vanet.control.simulation`: the loop integrated in time until rest (43), sampled.

A config becomes a :class:`Controller` in :mod:`vanet.runs.control`.
"""

from vanet.control.law import (
    Controller,
    ControlState,
    Multiplier,
    SubsystemOutput,
    Subsystems,
    VirtualKinematics,
)
from vanet.control.simulation import ControlResult, simulate

__all__ = [
    "ControlResult",
    "ControlState",
    "Controller",
    "Multiplier",
    "SubsystemOutput",
    "Subsystems",
    "VirtualKinematics",
    "simulate",
]
