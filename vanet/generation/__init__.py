r"""Trajectory-generation mode (Sec. III-A.2, III-B, III-C.2): frozen networks driven to equilibrium.

Each subsystem k owns a frozen network X_v^k = f^k(θ) and a planner (X_v^{k*}, W^k). Its
contribution to the motion is its weighted squared error (7) and steepest-descent vector (12)

.. math::
    E^k = ½ (X_v^{k*} - X_v^k)^T W^k (X_v^{k*} - X_v^k), \qquad
    δ^k = -∂E^k/∂θ = J_v^{kT} W^k (X_v^{k*} - X_v^k),

with J_v^k from the subsystem's network (:meth:`KinematicsNetwork.points_and_jacobian`). The input
units' state u moves by (4), θ = ḡ(u) (8) with the output function (24), and the multipliers by (6):

.. math::
    du/ds = η A ḡ' p, \quad p = Δ^TΛ + [θ(0) - θ], \qquad
    dλ^i/ds = η |δ| |θ(0) - θ| / Σ_k E^k.

The gain factor is re-derived (``docs/generation.md``: the printed (5) and (11) disagree) so that V
(9) decreases at a known rate:

.. math::
    A = \frac{½ |Δ^TΛ|^2 + |δ| |θ(0) - θ|}{|ḡ' p|^2}, \qquad dV/ds = -\frac{η}{2} |Δ^TΛ|^2

(``gain: quadratic``, the square of the printed (5), for which A tends to a constant as λ → ∞ as
Sec. III-A states), or with ½|Δ^TΛ| in the numerator and dV/ds = -η/2 |Δ^TΛ| (``gain: linear``,
the rate (11) as printed).

All subsystems start from the same θ(0) and obey the same law with the exchanged sums, so their
copies θ^i are identical: one θ per batch element is kept.

Modules: :mod:`~vanet.generation.output_function` (24), :mod:`~vanet.generation.solver` (options and
statuses), :mod:`~vanet.generation.subsystems` (holders), :mod:`~vanet.generation.flow` (the motion
equations), :mod:`~vanet.generation.generator` (the stepping), :mod:`~vanet.generation.stop_rule`
(when a motion ends: the flow's rest, or the early stop), :mod:`~vanet.generation.equilibrium`
(the equilibrium mode), :mod:`~vanet.generation.trajectory` (the result and its recording).
"""

from vanet.generation.flow import BLOCKED, Flow, Motion, Problem, Slope
from vanet.generation.generator import Generator
from vanet.generation.output_function import OutputFunction, output, output_inverse
from vanet.generation.solver import SolverConfig, Status
from vanet.generation.subsystems import Contribution, Kinematics, SubsystemGroup
from vanet.generation.trajectory import FIELDS, Trajectory

__all__ = [
    "BLOCKED",
    "FIELDS",
    "Contribution",
    "Flow",
    "Generator",
    "Kinematics",
    "Motion",
    "OutputFunction",
    "Problem",
    "Slope",
    "SolverConfig",
    "Status",
    "SubsystemGroup",
    "Trajectory",
    "output",
    "output_inverse",
]
