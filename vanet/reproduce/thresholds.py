"""The thresholds of the checks: what counts as reaching, moving, turning, overlapping."""

from __future__ import annotations

#: A generated point "reaches" its target within this distance [m]: 10 times the solver's default
#: convergence tolerance (0.1 mm), far below the paper's drawing scale (a 2 m workspace).
GENERATION_TOL = 1e-3
#: A controlled point "reaches" its target within this distance [m] at the final time: the dynamic
#: runs approach the goal asymptotically (docs/control.md: Fig. 12(a) is 8 mm off after 30 s).
CONTROL_TOL = 1e-2
#: Links 2 and 3 "overlap" when joint 3 is within this angle [rad] of ±π (the joint stop's final
#: penetration is ~1e-4 rad; docs/control.md).
OVERLAP = 0.05
#: A point "moves" toward or away from somewhere when it does so by more than this [m].
MOVE = 1e-3
#: A joint "turns" when it ends at least this far [rad] (about 3 degrees) from its start.
TURN = 0.05
#: H may rise between samples by this fraction of H(0): the integration error (docs/control.md).
H_RISE = 1e-7
