"""The thresholds of the checks, each a declared constant with its justification.

A check turns a sentence of the paper into a measured comparison; the number it compares against is
one of these constants, chosen from the paper's words or from physics before any run, never from
vanet's own result. Every :class:`~vanet.app.reproduce.results.Check` names the thresholds it uses
(``tests/test_reproduce.py`` fails if a check states a threshold that is not one of these, or one
that changes from run to run), and the report lists them with their reasons.
"""

from __future__ import annotations

import dataclasses


@dataclasses.dataclass(frozen=True)
class Threshold:
    """A check's threshold.

    Attributes:
        name: Short name, the key in :data:`THRESHOLDS`.
        value: The number.
        unit: Its unit.
        why: One line: why this number, from the paper's words or from physics.
    """

    name: str
    value: float
    unit: str
    why: str

    @property
    def text(self) -> str:
        """The threshold as a check's claim states it (lengths under 0.1 m in millimetres)."""
        from vanet.app.reproduce.results import fmt

        if self.unit == "m" and self.value < 0.1:
            return fmt(1000 * self.value, "mm")
        return fmt(self.value, self.unit)


#: "Reach(es) the goal" [m]: the distance within which a point has reached its target.
REACH = Threshold(
    "reach",
    1e-3,
    "m",
    "At an equilibrium of a redundant set every point is at its target, (15) and (45); 1 mm is 10 "
    "times the generation solver's stopping tolerance (0.1 mm) and 1/2000 of the 2 m workspace the "
    "figures draw.",
)
#: "Move(s) toward" a place [m]: the approach that counts as moving toward it.
MOVE = Threshold(
    "move",
    1e-3,
    "m",
    "A point moves toward a place when it ends nearer to it by more than the reach tolerance: "
    "less is not a motion the figure could show.",
)
#: "By rotating all joints" [rad]: the turn that counts as a rotation of a joint.
TURN = Threshold(
    "turn",
    0.05,
    "rad",
    "A turn of 0.05 rad (3°) moves the end of a 0.4 m link by 2 cm, 1 % of the 2 m workspace: the "
    "smallest rotation a stick figure of the paper's size shows.",
)
#: "Quite different" trajectories and postures [m].
DIFFERENT = Threshold(
    "different",
    0.1,
    "m",
    "Two postures (or paths) are quite different when some joint is a quarter of a link (0.1 m, 5 % "
    "of the workspace) away from its counterpart: a difference the eye sees at once in a figure.",
)
#: (43) "H decreases monotonically": the rise between samples, as a fraction of H(0).
H_RISE = Threshold(
    "H rise",
    1e-6,
    "H(0)",
    "The integrator (dopri5, rtol 1e-6) keeps every step's relative error below 1e-6, so a rise of "
    "H above 1e-6 H(0) between samples cannot be integration error.",
)
#: "At rest" (43): the joint speed [rad/s] below which the arm is still.
REST_VELOCITY = Threshold(
    "rest velocity",
    1e-4,
    "rad/s",
    "The equilibrium of (43) has θ̇ = 0; at 1e-4 rad/s the tip of the 2.8 m Table I arm moves "
    "less than 0.3 mm/s.",
)
#: "Keeps ... larger" on a curve (Fig. 13): the relative change a plotted curve shows.
CURVE = Threshold(
    "curve",
    0.01,
    "× 12(a)'s",
    "A curve of the paper's figure size (a few cm per axis) shows a change of 1 % of its value as "
    "about a line's width: less is not a difference Fig. 13 could show.",
)
#: Fig. 6 "can learn arm kinematics" and "converged to the corresponding link length" [m].
LEARNED = Threshold(
    "learned",
    1e-3,
    "m",
    "A learned network is good enough when its position error (or a weight's error in metres) is "
    "within the reach tolerance: then it can serve the generation mode.",
)

#: Every threshold by name.
THRESHOLDS: dict[str, Threshold] = {
    t.name: t for t in (REACH, MOVE, TURN, DIFFERENT, H_RISE, REST_VELOCITY, CURVE, LEARNED)
}
