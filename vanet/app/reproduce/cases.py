"""Fig. 2: the three cases of a virtual-arm set, through :meth:`VirtualArmSet.analyse`.

The paper's seven-joint planar arm with l = 3 (two translations and one rotation): (a) a virtual
end-point on the fourth link (redundant), (b) five virtual arms (over-constrained, 18 task
coordinates), (c) a virtual end-point on the sixth link (singular: one joint between it and the
actual end-point). The figure is missing, so the link lengths and the posture are vanet's: equal
0.3 m links and a bent posture with no two links aligned; the case of each set is the same at every
posture but the singular ones of the arm itself (``analyse`` samples eight more to tell them apart).
"""

from __future__ import annotations

import dataclasses
from collections.abc import Callable
from pathlib import Path

import matplotlib.pyplot as plt
import torch

from vanet.app.reproduce.results import Check, Number
from vanet.arms import PlanarArm
from vanet.arms.virtual import Case, CaseReport, VirtualArmSet, VirtualPoint

#: The seven-joint planar arm of Fig. 2 with pose coordinates (x, y, orientation): l = 3.
ARM = PlanarArm.uniform(7, 0.3, orientation=True)
#: A bent posture [rad] (no two links aligned, away from the arm's own singularities).
POSTURE = (0.3, -0.5, 0.7, 0.4, -0.6, 0.5, 0.2)
#: The three sets, by the paper's panel: the virtual end-points and then the actual end-effector.
SETS: dict[str, tuple[VirtualPoint, ...]] = {
    "a": (VirtualPoint.midpoint(4), VirtualPoint(7)),
    "b": (*(VirtualPoint.midpoint(k) for k in (2, 3, 4, 5, 6)), VirtualPoint(7)),
    "c": (VirtualPoint.midpoint(6), VirtualPoint(7)),
}
#: The case the paper names for each panel.
EXPECTED = {"a": Case.REDUNDANT, "b": Case.OVER_CONSTRAINED, "c": Case.SINGULAR}


@dataclasses.dataclass(frozen=True)
class Cases:
    """The case analysis of each panel of Fig. 2: panel -> :class:`CaseReport`."""

    reports: dict[str, CaseReport]


def run_cases(_: object = None) -> Cases:
    """Analyse the three sets of Fig. 2 at :data:`POSTURE`."""
    theta = torch.tensor(POSTURE, dtype=torch.float64)
    return Cases({k: VirtualArmSet(ARM, pts).analyse(theta) for k, pts in SETS.items()})


def case_is(panel: str) -> Callable[[Cases], Check]:
    """The check that panel ``panel``'s set is in the case the paper names."""

    def check(cs: Cases) -> Check:
        r = cs.reports[panel]
        want = EXPECTED[panel]
        return Check(
            f"Fig. 2({panel}) is {want.value}: {_WORDS[panel]}",
            r.case is want,
            f"{r.case.value}: {r.rows} task coordinates, {r.joints} joints, rank of J_v {r.rank}"
            f"; {r.reason}",
        )

    check.__name__ = f"case_is({panel})"
    return check


_WORDS = {
    "a": "fewer task coordinates (6) than joints (7), J_v of full rank",
    "b": "more task coordinates (18) than joints (7)",
    "c": "the rank of J_v below its task coordinates although they are fewer than the joints",
}


def case_numbers(cs: Cases) -> list[Number]:
    """Each panel's points, task coordinates, joints, rank and case."""
    rows = []
    for k, r in cs.reports.items():
        labels = ", ".join(p.label(ARM.n_joints) for p in SETS[k])
        rows.append(Number(f"Fig. 2({k}): points", labels))
        rows.append(
            Number(
                f"Fig. 2({k}): task coordinates, joints, rank of J_v", (r.rows, r.joints, r.rank)
            )
        )
        rows.append(Number(f"Fig. 2({k}): case", r.case.value))
    return rows


def draw_cases(cs: Cases, title: str, path: Path) -> None:
    """The arm at :data:`POSTURE` three times, each panel's virtual end-points marked."""
    theta = torch.tensor(POSTURE, dtype=torch.float64)
    joints = ARM.joint_positions(theta[None])[0][:, :2]
    fig, axes = plt.subplots(1, 3, figsize=(12, 4))
    for ax, (k, pts) in zip(axes, SETS.items()):
        ax.plot(*joints.T, "o-", color="0.3", lw=2, ms=3)
        where = ARM.points(theta[None], list(pts))[0][:, :2]
        ax.plot(*where[:-1].T, "s", color="tab:orange", ms=7, label="virtual end-points")
        ax.plot(*where[-1], "*", color="tab:red", ms=12, label="actual end-effector")
        ax.set_title(f"({k}) {cs.reports[k].case.value}")
        ax.set_aspect("equal")
        ax.set_xlabel("x [m]")
    axes[0].set_ylabel("y [m]")
    axes[0].legend(fontsize=7, loc="best")
    fig.suptitle(title)
    fig.savefig(path, dpi=100, bbox_inches="tight")
    plt.close(fig)
