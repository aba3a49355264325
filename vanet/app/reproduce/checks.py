"""Checks: the paper's claims, measured. Each returns a :class:`~vanet.app.reproduce.results.Check`.

A check compares a measured quantity of a run with a threshold of :mod:`vanet.app.reproduce.thresholds`
(or with nothing: "never inside an obstacle"), names that threshold, and states it in its claim, so
that the claim's words are the same whatever the run. ``beyond(check)`` marks a check the figure's
paragraph does not claim: it is reported, but does not enter the verdict.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Callable
from typing import Any

import torch

from vanet.app.reproduce.figure_runs import Comparison, Motion, Training
from vanet.app.reproduce.rest_point import rest_errors
from vanet.app.reproduce.results import Check, fmt
from vanet.app.reproduce.thresholds import (
    CURVE,
    DIFFERENT,
    H_RISE,
    LEARNED,
    MOVE,
    REACH,
    REST_VELOCITY,
    TURN,
)

#: A check: a function of the figure's run.
CheckFn = Callable[[Any], Check]


def beyond(check: CheckFn) -> CheckFn:
    """``check``, marked as beyond the paper (reported, not part of the verdict)."""

    def marked(run: Any) -> Check:
        return dataclasses.replace(check(run), paper=False)

    marked.__name__ = marked.__qualname__ = f"beyond({check.__name__})"
    return marked


# ----------------------------------------------------------------------------------------------
# Motions (generation and control)


def reaches(*which: str) -> CheckFn:
    """The named points end within :data:`REACH` of their targets (a controlled arm also still).

    A generated motion ends at the flow's rest (or the step limit: its status says which). For a
    controlled one the measured text adds where it would come to rest from its last sample (the
    equilibrium δ = 0 of (44), :mod:`vanet.app.reproduce.rest_point`): a run stopped by the time
    cap tells whether the cap or the gains keep the point off its target.
    """

    def check(mo: Motion) -> Check:
        err = {w: float(mo.error[mo.labels.index(w)]) for w in which}
        names = " and ".join(which)
        ok = all(e <= REACH.value for e in err.values())
        measured = ", ".join(f"{w} {fmt(1000 * e, 'mm')}" for w, e in err.items())
        if mo.method == "generation":
            return Check(
                f"{names} within {REACH.text} of G at the end (the flow's rest or the step limit)",
                ok,
                f"{measured} at {mo.where()}",
                ("reach",),
            )
        assert mo.dtheta is not None  # a controlled motion has its velocities
        speed = float(mo.dtheta[-1].abs().max())
        rest = rest_errors(mo)
        at_rest = ", ".join(
            f"{w} {fmt(1000 * float(rest[mo.labels.index(w)]), 'mm')}" for w in which
        )
        return Check(
            f"{names} at rest (max|θ̇_j| < {REST_VELOCITY.text}) within {REACH.text} of G",
            ok and speed < REST_VELOCITY.value,
            f"{measured}, max|θ̇_j| {fmt(speed, 'rad/s')} at {mo.where()}; its rest point "
            f"(δ = 0): {at_rest}",
            ("reach", "rest velocity"),
        )

    check.__name__ = f"reaches({', '.join(which)})"
    return check


def moves_toward_goal(which: str) -> CheckFn:
    """The named point ends nearer its goal than it started, by more than :data:`MOVE`."""

    def check(mo: Motion) -> Check:
        k = mo.labels.index(which)
        before = float((mo.points[0, k] - mo.targets[k]).norm())
        after = float(mo.error[k])
        return Check(
            f"{which} moves toward G (ends nearer by more than {MOVE.text})",
            before - after > MOVE.value,
            f"distance from G {fmt(before, 'm')} → {fmt(after, 'm')}",
            ("move",),
        )

    check.__name__ = f"moves_toward_goal({which})"
    return check


def every_joint_turns(mo: Motion) -> Check:
    """Every joint ends at least :data:`TURN` from its start ("by rotating all joints")."""
    turn = (mo.theta[-1] - mo.theta[0]).abs()
    j = int(turn.argmin())
    return Check(
        f"every joint turns by more than {TURN.text}",
        bool((turn > TURN.value).all()),
        f"smallest |θ_j(end) − θ_j(0)| = {fmt(float(turn[j]), 'rad')} (joint {j + 1})",
        ("turn",),
    )


def virtual_points_toward_goal(mo: Motion) -> Check:
    """The virtual points move toward the end-effector's goal; none moves away.

    Measured along the direction from each point's start to G.
    """
    goal = mo.targets[-1]
    start, end = mo.points[0, mo.virtual], mo.points[-1, mo.virtual]
    toward = ((end - start) * (goal - start)).sum(-1) / (goal - start).norm(dim=-1)
    closer = int((toward > MOVE.value).sum())
    away = [mo.labels[k] for k, t in zip(mo.virtual, toward.tolist()) if t < -MOVE.value]
    return Check(
        f"the virtual points move toward G (none away from it by more than {MOVE.text})",
        closer > 0 and not away,
        f"{closer} of {len(mo.virtual)} move toward G"
        + (f", {len(away)} away ({', '.join(away)})" if away else "")
        + f"; displacement toward G {fmt(1000 * float(toward.min()), 'mm')} to "
        f"{fmt(1000 * float(toward.max()), 'mm')}",
        ("move",),
    )


def _movable(mo: Motion) -> list[int]:
    """The virtual points beyond link 1 (those on link 1 keep their distance to the base)."""
    return [k for k in mo.virtual if mo.links[k] > 1]


def virtual_points_toward_base(mo: Motion) -> Check:
    """Every virtual point beyond link 1 ends nearer the base than it started."""
    movable = _movable(mo)
    start = mo.points[0, movable].norm(dim=-1)
    end = mo.points[-1, movable].norm(dim=-1)
    nearer = int((end < start - MOVE.value).sum())
    return Check(
        f"every virtual point beyond link 1 ends nearer the base than it started (by more than "
        f"{MOVE.text}; points on link 1 keep their distance whatever θ)",
        nearer == len(movable),
        f"{nearer} of {len(movable)} nearer; mean distance from the base "
        f"{fmt(float(start.mean()), 'm')} → {fmt(float(end.mean()), 'm')}",
        ("move",),
    )


def nearer_base_than_reference(mo: Motion) -> Check:
    """Every virtual point beyond link 1 ends nearer the base than without the base pull.

    The reference is the same scene without the pull (:attr:`Motion.reference`).
    """
    ref = mo.reference
    assert ref is not None, "the figure names no reference run"
    movable = _movable(mo)
    with_pull = mo.points[-1, movable].norm(dim=-1)
    without = ref.final_points([mo.vpoints[k] for k in movable]).norm(dim=-1)
    nearer = int((with_pull < without - MOVE.value).sum())
    return Check(
        f"the posture winds toward the base: every virtual point beyond link 1 ends nearer the "
        f"base than without the base pull (by more than {MOVE.text})",
        nearer == len(movable),
        f"{nearer} of {len(movable)} nearer; mean distance from the base "
        f"{fmt(float(without.mean()), 'm')} without, {fmt(float(with_pull.mean()), 'm')} with",
        ("move",),
    )


def winds_around_base(mo: Motion) -> Check:
    """The posture winds around the base: no joint beyond link 1 reaches out past the goal's circle.

    The chain beyond link 1 is four links long (1.6 m on the paper's arm) and ends at G; when every
    joint stays within |G| + :data:`DIFFERENT` of the base, that length cannot reach out and back
    and is folded around the base. A posture that reaches out toward G and back in (Fig. 8(a)'s arc)
    puts a joint farther out than that. The angle the chain turns around the base is reported.
    """
    goal = float(mo.targets[-1].norm())
    joints = mo.joints[-1, 2:]  # joints 3 .. m and the end-effector (joint 2 is on link 1's end)
    radius = joints.norm(dim=-1)
    far = int(radius.argmax())
    angle = torch.atan2(mo.joints[-1, 1:, 1], mo.joints[-1, 1:, 0])
    turned = float((torch.remainder(angle.diff() + math.pi, 2 * math.pi) - math.pi).sum())
    return Check(
        "the posture winds around the base: no joint beyond link 1 lies farther from the base "
        f"than G by more than {DIFFERENT.text}",
        float(radius.max()) <= goal + DIFFERENT.value,
        f"farthest joint {far + 3 if far + 3 <= len(mo.theta[-1]) else 'end-effector'} at "
        f"{fmt(float(radius.max()), 'm')}, G at {fmt(goal, 'm')}; the chain beyond link 1 turns "
        f"{fmt(turned, 'rad')} around the base",
        ("different",),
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
    """(43): H never increases (up to the integration error :data:`H_RISE`)."""
    rise = float(mo.energy.diff().max())
    h0 = float(mo.energy[0])
    return Check(
        f"(43): H never increases (rise between samples <= {H_RISE.text})",
        rise <= H_RISE.value * h0,
        f"largest change {fmt(rise, 'J')}, H {fmt(h0, 'J')} → {fmt(float(mo.energy[-1]), 'J')}",
        ("H rise",),
    )


def joint3_passes_minus_pi(mo: Motion) -> Check:
    """Joint 3 turns through −π: links 2 and 3 pass over each other (Fig. 12(a))."""
    th3 = mo.theta[:, 2]
    crossed = bool((th3 <= -math.pi).any())
    return Check(
        "joint 3 rotates largely: it turns through −π during the motion (links 2 and 3 pass over "
        "each other)",
        crossed,
        f"θ_3: {fmt(float(th3[0]), 'rad')} → {fmt(float(th3[-1]), 'rad')}, smallest "
        f"{fmt(float(th3.min()), 'rad')}",
    )


def links_never_overlap(mo: Motion) -> Check:
    """Joint 3 never reaches ±π (Figs. 12(b), (c)): links 2 and 3 never lie on each other."""
    largest = float(mo.theta[:, 2].abs().max())
    return Check(
        "links 2 and 3 never overlap (|θ_3| < π at every sample)",
        largest < math.pi,
        f"largest |θ_3| {fmt(largest, 'rad')} (π = {fmt(math.pi, 'rad')})",
    )


# ----------------------------------------------------------------------------------------------
# Fig. 6: training


def weights_converge(tr: Training) -> Check:
    """Every trainable weight within :data:`LEARNED` of its link length (share) at the end."""
    err = {r.network.figure: r.weight_error() for r in tr.runs.values()}
    return Check(
        f"every weight converges to its link length (within {LEARNED.text})",
        all(e <= LEARNED.value for e in err.values()),
        ", ".join(f"{k}: largest |w − l| {fmt(e, 'm')}" for k, e in err.items()),
        ("learned",),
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
    """Both networks learn the kinematics: RMS position error below :data:`LEARNED`.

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
        f"below {LEARNED.text}",
        all(x < LEARNED.value for x in rms.values()),
        ", ".join(f"{k}: {fmt(1000 * x, 'mm')}" for k, x in rms.items()),
        ("learned",),
    )


# ----------------------------------------------------------------------------------------------
# Comparisons: Fig. 8's figures with each other, Fig. 13's potentials


def _pairs(cmp: Comparison, distance: Callable[[Motion, Motion], float]) -> list[tuple]:
    keys = list(cmp.runs)
    return sorted(
        (distance(cmp.runs[a], cmp.runs[b]), a, b)
        for i, a in enumerate(keys)
        for b in keys[i + 1 :]
    )


def _posture_distance(a: Motion, b: Motion) -> float:
    """The largest distance between corresponding joints of two final postures [m]."""
    return float((a.joints[-1] - b.joints[-1]).norm(dim=-1).max())


def _path_distance(a: Motion, b: Motion) -> float:
    """The largest Hausdorff distance between the paths two motions sweep with each joint [m]."""
    d = torch.cdist(a.joints.transpose(0, 1), b.joints.transpose(0, 1))  # (m + 1, Ta, Tb)
    return float(torch.maximum(d.amin(-1).amax(-1), d.amin(-2).amax(-1)).max())


def postures_differ(cmp: Comparison) -> Check:
    """Every two figures' final postures are quite different (:data:`DIFFERENT`)."""
    (low, a, b), *_ = _pairs(cmp, _posture_distance)
    ok = low > DIFFERENT.value
    return Check(
        f"the final postures are quite different: in every two figures some joint ends more than "
        f"{DIFFERENT.text} from its counterpart",
        ok,
        f"closest pair {a}, {b}: largest joint distance {fmt(low, 'm')}",
        ("different",),
    )


def trajectories_differ(cmp: Comparison) -> Check:
    """Every two figures' generated trajectories are quite different (:data:`DIFFERENT`)."""
    (low, a, b), *_ = _pairs(cmp, _path_distance)
    return Check(
        f"the generated trajectories are quite different: in every two figures some joint's path "
        f"lies more than {DIFFERENT.text} from its counterpart (Hausdorff distance)",
        low > DIFFERENT.value,
        f"closest pair {a}, {b}: largest path distance {fmt(low, 'm')}",
        ("different",),
    )


def _arrived(cmp: Comparison, *keys: str) -> str:
    """Why some of the runs ``keys`` do not rest within :data:`REACH` of G ("": all do; Fig. 13).

    Fig. 13's sentence explains how 12(b) and 12(c) reach the goal without the overlap: a
    comparison of their potentials means something only between runs that reach it.
    """
    short = []
    for k in keys:
        mo = cmp.runs[k]
        speed = float(mo.dtheta[-1].abs().max()) if mo.dtheta is not None else 0.0
        err = float(mo.error[-1])
        if err > REACH.value or speed >= REST_VELOCITY.value:
            short.append(f"{k} ends {fmt(1000 * err, 'mm')} from G at {mo.where()}")
    return "; ".join(short)


def displacement_smallest_with_q2(cmp: Comparison) -> Check:
    """Q2 (Fig. 12(b)) ends with a smaller joint displacement than Q1 (Fig. 12(a)), both at G."""
    a, b = (float(cmp.runs[k].raw.displacement[-1]) for k in ("fig12a", "fig12b"))
    # ½|θ(0) − θ|² -> |θ(0) − θ| [rad], compared with the smallest visible turn
    da, db = math.sqrt(2 * a), math.sqrt(2 * b)
    short = _arrived(cmp, "fig12a", "fig12b")
    return Check(
        "Q2 (47) keeps the joint displacement smaller: 12(b) and 12(a) both at rest within "
        f"{REACH.text} of G (max|θ̇_j| < {REST_VELOCITY.text}), 12(b)'s final |θ(0) − θ| smaller "
        f"by more than {TURN.text}",
        not short and da - db > TURN.value,
        f"12(a) {fmt(da, 'rad')}, 12(b) {fmt(db, 'rad')}" + (f"; {short}" if short else ""),
        ("reach", "rest velocity", "turn"),
    )


def manipulability_largest_with_q3(cmp: Comparison) -> Check:
    """Q3 (Fig. 12(c)) ends with a larger manipulability than Q1 (Fig. 12(a)), both at G."""
    a, c = (float(cmp.runs[k].raw.manipulability[-1]) for k in ("fig12a", "fig12c"))
    short = _arrived(cmp, "fig12a", "fig12c")
    return Check(
        "Q3 (48) keeps the manipulability larger: 12(c) and 12(a) both at rest within "
        f"{REACH.text} of G (max|θ̇_j| < {REST_VELOCITY.text}), 12(c)'s final √det(J Jᵀ) above "
        f"12(a)'s by more than {CURVE.text}",
        not short and c - a > CURVE.value * a,
        f"12(a) {fmt(a, 'm²')}, 12(c) {fmt(c, 'm²')}" + (f"; {short}" if short else ""),
        ("reach", "rest velocity", "curve"),
    )


def manipulability_dips_at_minus_pi(cmp: Comparison) -> Check:
    """In Fig. 12(a) the manipulability is lower where joint 3 passes −π than at start and end."""
    r = cmp.runs["fig12a"].raw
    crossing = (r.theta[:, 2] <= -math.pi).nonzero()
    if len(crossing) == 0:
        return Check(_DIP, False, "joint 3 never reaches −π in 12(a)")
    w = r.manipulability
    at = float(w[int(crossing[0])])
    return Check(
        _DIP,
        at < float(w[0]) and at < float(w[-1]),
        f"at the crossing {fmt(at, 'm²')}, at the start {fmt(float(w[0]), 'm²')}, at the end "
        f"{fmt(float(w[-1]), 'm²')}",
    )


_DIP = (
    "the manipulability (48) decreases near θ_3 = −π: in 12(a) it is lower where joint 3 passes −π "
    "than at the start and at the end"
)
