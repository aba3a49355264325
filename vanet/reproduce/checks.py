"""Checks: the paper's claims, measured. Each returns a :class:`~vanet.reproduce.results.Check`."""

from __future__ import annotations

import math
from collections.abc import Callable

from vanet.reproduce.results import Check, fmt
from vanet.reproduce.runs import Comparison, Motion, Training
from vanet.reproduce.thresholds import H_RISE, MOVE, OVERLAP, TURN


def reaches(*which: str) -> Callable[[Motion], Check]:
    """The named points (labels) end within the method's tolerance of their targets."""

    def check(mo: Motion) -> Check:
        err = {w: float(mo.error[mo.labels.index(w)]) for w in which}
        names = " and ".join(which)
        end = (
            f"s = {fmt(float(mo.time[-1]))}"
            if mo.method == "generation"
            else f"t = {fmt(float(mo.time[-1]), 's')}"
        )
        return Check(
            f"{names} within {fmt(1000 * mo.tol, 'mm')} of G at the end",
            all(e <= mo.tol for e in err.values()),
            ", ".join(f"{w} {fmt(1000 * e, 'mm')}" for w, e in err.items())
            + f" at {end} ({mo.status})",
        )

    return check


def every_joint_turns(mo: Motion) -> Check:
    """Every joint ends at least :data:`TURN` from its start ("by rotating all joints")."""
    turn = (mo.theta[-1] - mo.theta[0]).abs()
    j = int(turn.argmin())
    return Check(
        f"every joint turns by more than {fmt(TURN, 'rad')}",
        bool((turn > TURN).all()),
        f"smallest |θ_j(end) − θ_j(0)| = {fmt(float(turn[j]), 'rad')} (joint {j + 1})",
    )


def virtual_points_toward_goal(mo: Motion) -> Check:
    """The virtual points move toward the end-effector's goal; none moves away.

    Measured along the direction from each point's start to G.
    """
    goal = mo.targets[-1]
    start, end = mo.points[0, mo.virtual], mo.points[-1, mo.virtual]
    toward = ((end - start) * (goal - start)).sum(-1) / (goal - start).norm(dim=-1)
    closer = int((toward > MOVE).sum())
    away = [mo.labels[k] for k, t in zip(mo.virtual, toward.tolist()) if t < -MOVE]
    return Check(
        "the virtual points move toward G (none away from it by more than "
        f"{fmt(1000 * MOVE, 'mm')})",
        closer > 0 and not away,
        f"{closer} of {len(mo.virtual)} move toward G"
        + (f", {len(away)} away ({', '.join(away)})" if away else "")
        + f"; displacement toward G {fmt(1000 * float(toward.min()), 'mm')} to "
        f"{fmt(1000 * float(toward.max()), 'mm')}",
    )


def virtual_points_toward_base(mo: Motion) -> Check:
    """Every virtual point beyond link 1 ends nearer the base (those on link 1 cannot)."""
    movable = [k for k in mo.virtual if mo.links[k] > 1]
    start = mo.points[0, movable].norm(dim=-1)
    end = mo.points[-1, movable].norm(dim=-1)
    nearer = int((end < start - MOVE).sum())
    return Check(
        "every virtual point beyond link 1 ends nearer the base (points on link 1 keep their "
        "distance whatever θ)",
        nearer == len(movable),
        f"{nearer} of {len(movable)} nearer; mean distance from the base "
        f"{fmt(float(start.mean()), 'm')} → {fmt(float(end.mean()), 'm')}",
    )


def limits_hold(mo: Motion) -> Check:
    """Every joint stays within its limits (25) at every row; the tightest joint's range shown."""
    lo, hi = mo.limits[:, 0], mo.limits[:, 1]
    inside = bool(((mo.theta >= lo) & (mo.theta <= hi)).all())
    j = int((hi - lo).argmin())
    return Check(
        "(25): every joint within its limits at every step",
        inside,
        f"joint {j + 1} in [{fmt(float(mo.theta[:, j].min()))}, {fmt(float(mo.theta[:, j].max()))}]"
        f" rad, limits [{fmt(float(lo[j]))}, {fmt(float(hi[j]))}] rad; every joint within: "
        f"{'yes' if inside else 'no'}",
    )


def fixed_joints_hold(mo: Motion) -> Check:
    """The fixed joints (26) never move."""
    idx = [j - 1 for j in mo.fixed]
    moved = float((mo.theta[:, idx] - mo.theta[0, idx]).abs().max())
    return Check(
        f"(26): fixed joint{'s' if len(mo.fixed) > 1 else ''} "
        f"{', '.join(map(str, mo.fixed))} never move{'' if len(mo.fixed) > 1 else 's'}",
        moved == 0.0,
        f"largest motion {fmt(moved, 'rad')}",
    )


def no_collision(mo: Motion) -> Check:
    """No link ever enters an obstacle (clearance > 0 at every row)."""
    low = float(mo.clearance.min())
    return Check("no collision: clearance > 0 at every step", low > 0, f"{fmt(1000 * low, 'mm')}")


def h_never_rises(mo: Motion) -> Check:
    """(43): H never increases (up to the integration error :data:`H_RISE` H(0))."""
    rise = float(mo.energy.diff().max())
    h0 = float(mo.energy[0])
    return Check(
        f"(43): H never increases (rise between samples <= {fmt(H_RISE)} H(0))",
        rise <= H_RISE * h0,
        f"largest change {fmt(rise, 'J')}, H {fmt(h0, 'J')} → {fmt(float(mo.energy[-1]), 'J')}",
    )


def links_overlap(mo: Motion) -> Check:
    """Joint 3 turns largely and ends at ±π: links 2 and 3 overlap (Fig. 12(a))."""
    th3 = mo.theta[:, 2]
    off = abs(abs(float(th3[-1])) - math.pi)
    return Check(
        f"joint 3 rotates largely and ends within {fmt(OVERLAP, 'rad')} of ±π (links 2 and 3 "
        "overlap)",
        off < OVERLAP,
        f"θ_3: {fmt(float(th3[0]), 'rad')} → {fmt(float(th3[-1]), 'rad')}",
    )


def links_never_overlap(mo: Motion) -> Check:
    """Joint 3 never comes within :data:`OVERLAP` of ±π (Figs. 12(b), (c))."""
    closest = float((mo.theta[:, 2].abs() - math.pi).abs().min())
    return Check(
        f"links 2 and 3 never overlap (joint 3 never within {fmt(OVERLAP, 'rad')} of ±π)",
        closest >= OVERLAP,
        f"closest approach of |θ_3| to π: {fmt(closest, 'rad')}",
    )


def weights_converge(tr: Training) -> Check:
    """Every trainable weight within 1 mm of its link length (share) at the end."""
    err = {r.network.figure: r.weight_error() for r in tr.runs.values()}
    return Check(
        "every weight converges to its link length (within 1 mm)",
        all(e <= 1e-3 for e in err.values()),
        ", ".join(f"{k}: largest |w − l| {fmt(e, 'm')}" for k, e in err.items()),
    )


def recursive_learns_faster(tr: Training) -> Check:
    """Fig. 5(b)'s E_v lies below Fig. 5(a)'s after every iteration."""
    a, b = tr.runs["cumulative"].history.loss, tr.runs["recursive"].history.loss
    below = int((b[1:] < a[1:]).sum())
    return Check(
        "Fig. 5(b) learns faster: its E_v below Fig. 5(a)'s after every iteration",
        below == len(a) - 1,
        f"below at {below} of {len(a) - 1} iterations; final E_v {fmt(float(a[-1]), 'm²')} "
        f"(5(a)) vs {fmt(float(b[-1]), 'm²')} (5(b))",
    )


def both_learn(tr: Training) -> Check:
    """Both networks learn the kinematics: RMS position error below 1 mm over the teaching set.

    RMS = √(2 E_v / (N n)) over the N teaching postures and n subsystems (E_v (3) is summed).
    """
    rms = {
        r.network.figure: math.sqrt(
            2 * float(r.history.loss[-1]) / (tr.patterns * r.network.n_points)
        )
        for r in tr.runs.values()
    }
    return Check(
        "both networks learn the kinematics: RMS position error over the teaching postures "
        "below 1 mm",
        all(x < 1e-3 for x in rms.values()),
        ", ".join(f"{k}: {fmt(1000 * x, 'mm')}" for k, x in rms.items()),
    )


def displacement_smallest_with_q2(cmp: Comparison) -> Check:
    """Q2 (Fig. 12(b)) ends with a smaller joint displacement than Q1 (Fig. 12(a))."""
    a, b = (float(cmp.runs[k].raw.displacement[-1]) for k in ("fig12a", "fig12b"))
    return Check(
        "Q2 (47) keeps the joint displacement smaller: final ½|θ(0) − θ|² of 12(b) below 12(a)'s",
        b < a,
        f"12(a) {fmt(a, 'rad²')}, 12(b) {fmt(b, 'rad²')}",
    )


def manipulability_largest_with_q3(cmp: Comparison) -> Check:
    """Q3 (Fig. 12(c)) ends with a larger manipulability than Q1 (Fig. 12(a))."""
    a, c = (float(cmp.runs[k].raw.manipulability[-1]) for k in ("fig12a", "fig12c"))
    return Check(
        "Q3 (48) keeps the manipulability larger: final √det(J Jᵀ) of 12(c) above 12(a)'s",
        c > a,
        f"12(a) {fmt(a, 'm²')}, 12(c) {fmt(c, 'm²')}",
    )
