"""Distributed PTP control on the arm's dynamics (Sec. IV, eqs. (31)-(43)).

- :mod:`vanet.control.law`: each subsystem's torque from its own virtual arm (32)-(33), the common
  multiplier μ = γ(q) (40)-(42) and the closed loop with its energy H (31), (34)-(39).
- :mod:`vanet.control.simulation`: the loop integrated in time until rest (43), sampled; one run
  or a batch of runs side by side, each with its own steps.
- :mod:`vanet.control.arm_control`: :func:`control_arm`, the whole run on an arm in one call.
- :mod:`vanet.control.options`: :class:`ControlOptions`, how a simulation runs (its time, rest
  tests, sampling, backend).
- :mod:`vanet.control.control_backend`, :mod:`vanet.control.compiled_loop`: the steps by a compiled kernel
  (:mod:`vanet.kernels.control_step`) instead of the eager loop.
- :mod:`vanet.control.control_result`: the sampled runs and how each ended.

A config becomes a :class:`Controller` in :mod:`vanet.app.recipes.control_recipe`.
"""

from vanet.control.arm_control import control_arm
from vanet.control.control_result import ControlBatch, ControlResult, Status
from vanet.control.law import (
    Controller,
    ControlState,
    Multiplier,
    Plant,
    SubsystemOutput,
    Subsystems,
    VirtualKinematics,
)
from vanet.control.options import BACKENDS, ControlOptions
from vanet.control.simulation import simulate, simulate_batch

__all__ = [
    "BACKENDS",
    "ControlBatch",
    "ControlOptions",
    "ControlResult",
    "ControlState",
    "Controller",
    "Multiplier",
    "Plant",
    "Status",
    "SubsystemOutput",
    "Subsystems",
    "VirtualKinematics",
    "control_arm",
    "simulate",
    "simulate_batch",
]
