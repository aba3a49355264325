"""The report's stricter checks: each fails on a constructed counter-example and passes where it holds.

Winding around the base (Fig. 8(d)), the compared runs of Fig. 13 at their goal, the rest point of a
controlled run, Fig. 2's cases, the Fig. 14 scene family within joint 3's reach.
"""

from __future__ import annotations

import dataclasses
import math
from types import SimpleNamespace

import pytest
import torch
from conftest import CONFIGS

from vanet.app import reproduce as rp
from vanet.app.config import load_config
from vanet.app.reproduce import cases, scenes
from vanet.app.reproduce.rest_point import rest_point
from vanet.arms import PlanarArm
from vanet.arms.virtual import VirtualPoint

F64 = torch.float64


def motion(name: str) -> rp.Motion:
    cfg = load_config(CONFIGS / f"{name}.yaml", rp.KINDS["generate"].schema())
    return rp.KINDS["generate"].run(cfg)


@pytest.fixture(scope="module")
def fig8a():
    return motion("fig8a")


def coiled(arm, radius: float = 0.6) -> torch.Tensor:
    """(5,) a posture whose joints 3 .. 5 and end-effector lie on the circle ``radius`` [m] about
    the base, each link a chord of it: the chain beyond link 1 wound around the base."""
    l = 0.4
    j2 = torch.tensor([l, 0.0], dtype=F64)
    # joint 3: at ``radius`` from the base and l from joint 2 (the upper intersection)
    x = (radius**2 - l**2 + l**2) / (2 * l)  # along the base-joint 2 axis
    p = [torch.zeros(2, dtype=F64), j2, torch.tensor([x, math.sqrt(radius**2 - x**2)], dtype=F64)]
    step = 2 * math.asin(l / (2 * radius))  # the angle a chord of length l subtends
    turn = torch.tensor([[math.cos(step), -math.sin(step)], [math.sin(step), math.cos(step)]])
    for _ in range(3):
        p.append(turn.to(F64) @ p[-1])
    absolute = torch.stack([torch.atan2(*(b - a).flip(0)) for a, b in zip(p[:-1], p[1:])])
    theta = torch.cat((absolute[:1], absolute.diff()))
    joints = arm.joint_positions(theta[None])[0][:, :2]
    assert torch.allclose(joints, torch.stack(p), atol=1e-12)  # the construction is the arm's
    return theta


def with_final_posture(mo: rp.Motion, theta: torch.Tensor) -> rp.Motion:
    """``mo`` ending at ``theta`` with its end-effector's target there (a motion that arrived)."""
    thetas = torch.stack((mo.theta[0], theta))
    joints = mo.arm.joint_positions(thetas)[..., :2]
    points = mo.arm.points(thetas, list(mo.vpoints))
    targets = mo.targets.clone()
    targets[-1] = points[-1, -1]
    return dataclasses.replace(mo, theta=thetas, joints=joints, points=points, targets=targets)


def test_winding_holds_for_a_coiled_posture_and_fails_for_fig8a(fig8a):
    check = rp.checks.winds_around_base
    assert not check(fig8a).passed  # Fig. 8(a)'s arc reaches out toward G and back
    wound = with_final_posture(fig8a, coiled(fig8a.arm))
    assert check(wound).passed
    assert check(wound).claim == check(fig8a).claim  # the claim is the run's business only


def test_winding_judges_fig8d_at_rest():
    mo = motion("fig8d")
    out = rp.checks.winds_around_base(mo)
    # the measured text gives the farthest joint and G's distance behind the verdict
    far = float(mo.joints[-1, 2:].norm(dim=-1).max())
    assert out.passed == (far <= float(mo.targets[-1].norm()) + rp.THRESHOLDS["different"].value)
    assert f"G at {rp.fmt(float(mo.targets[-1].norm()), 'm')}" in out.measured


# -- Fig. 13: potentials compared between runs at their goal ------------------------------------


def control_like(mo: rp.Motion, displacement: float, manipulability: float, short: float = 0.0):
    """A controlled motion at rest with the given final ½|θ(0) − θ|² and √det(J Jᵀ); its
    end-effector ``short`` [m] from G."""
    targets = mo.targets.clone()
    targets[-1] = mo.points[-1, -1] + torch.tensor([short, 0.0], dtype=F64)
    raw = SimpleNamespace(
        theta=mo.theta,
        displacement=torch.tensor([displacement], dtype=F64),
        manipulability=torch.tensor([manipulability], dtype=F64),
    )
    return dataclasses.replace(
        mo,
        method="control",
        dtheta=torch.zeros_like(mo.theta),
        raw=raw,
        targets=targets,
        status="at_goal",
        weights=torch.full_like(mo.targets, 100.0),
    )


def test_fig13_compares_only_runs_that_reach_the_goal(fig8a):
    a = control_like(fig8a, 7.8, 1.40)
    b = control_like(fig8a, 0.4, 1.40)
    c = control_like(fig8a, 7.8, 1.55)
    q2, q3 = rp.checks.displacement_smallest_with_q2, rp.checks.manipulability_largest_with_q3
    assert q2(rp.Comparison({"fig12a": a, "fig12b": b})).passed
    assert q3(rp.Comparison({"fig12a": a, "fig12c": c})).passed
    # the same numbers, but 12(b) or 12(c) left 10 mm short of G: no longer a comparison of runs
    # that reach it (the report's 1 mm)
    b_short, c_short = (control_like(fig8a, *v, short=0.01) for v in ((0.4, 1.40), (7.8, 1.55)))
    out = q2(rp.Comparison({"fig12a": a, "fig12b": b_short}))
    assert not out.passed and "fig12b ends 10 mm from G" in out.measured
    assert not q3(rp.Comparison({"fig12a": a, "fig12c": c_short})).passed
    # both at G, but no difference a figure could show (under 0.05 rad; under 1 %)
    assert not q2(rp.Comparison({"fig12a": a, "fig12b": control_like(fig8a, 7.79, 1.4)})).passed
    assert not q3(rp.Comparison({"fig12a": a, "fig12c": control_like(fig8a, 7.8, 1.41)})).passed


# -- the rest point of a controlled run ---------------------------------------------------------


def test_the_rest_point_is_where_delta_vanishes():
    arm = PlanarArm.uniform(3, 0.5)
    ee = [VirtualPoint(3)]
    start = torch.tensor([0.2, 0.4, 0.3], dtype=F64)
    target = torch.tensor([[0.3, 0.9]], dtype=F64)
    weights = torch.tensor([[300.0, 100.0]], dtype=F64)
    theta = rest_point(arm, ee, target, weights, start)
    # reachable: the end-effector at the target (a few ulp of the 1 m arm's coordinates)
    assert float((arm.points(theta[None], ee)[0] - target).norm()) < 1e-12
    # two points pulled apart (over-constrained): E's stationary point, δ = Jᵀ W e = 0
    two = [VirtualPoint(2), VirtualPoint(3)]
    targets = torch.tensor([[0.0, -0.9], [0.3, 0.9]], dtype=F64)
    w2 = torch.tensor([[10.0, 10.0], [300.0, 100.0]], dtype=F64)
    theta = rest_point(arm, two, targets, w2, start)
    e = (targets - arm.points(theta[None], two)[0]).reshape(-1)
    jac = arm.jacobian(theta[None], two)[0].reshape(4, 3)
    delta = jac.T @ (w2.reshape(-1) * e)
    # relative to the pull at the start; the LM steps stop at a 1e-12 rad step
    e0 = (targets - arm.points(start[None], two)[0]).reshape(-1)
    assert float(delta.norm()) < 1e-9 * float((w2.reshape(-1) * e0).norm())


def test_a_controlled_run_short_of_g_reports_its_rest_point(fig8a):
    mo = control_like(fig8a, 7.8, 1.4, short=0.01)
    out = rp.checks.reaches("end-effector")(mo)
    assert not out.passed
    # its rest point from the last sample: the end-effector's target is reachable, so there
    assert "its rest point (δ = 0): end-effector" in out.measured
    rest = out.measured.split("its rest point (δ = 0): end-effector ")[1]
    assert float(rest.split(" mm")[0]) < 1e-3


# -- Fig. 2 -------------------------------------------------------------------------------------


def test_fig2_cases_hold_for_the_papers_sets_and_fail_for_the_others():
    got = cases.run_cases()
    for panel in "abc":
        assert cases.case_is(panel)(got).passed, panel
    swapped = cases.Cases({"a": got.reports["c"], "b": got.reports["a"], "c": got.reports["b"]})
    for panel in "abc":
        assert not cases.case_is(panel)(swapped).passed, panel


# -- Fig. 14's scenes ---------------------------------------------------------------------------


def test_fig14_goals_are_within_joint_3s_reach_by_construction():
    cfg = load_config(CONFIGS / "fig14a.yaml", rp.KINDS["control"].schema())
    arm = cfg.arm.build()
    lengths = tuple(arm.lengths().tolist())
    for seed in range(rp.registry.FIG14.size):
        goal = scenes.scene("fig14", cfg, seed).goal
        theta = scenes.fig14_witness(goal, lengths)
        # joint 3 and the end-effector both on G (the figure's two points; closed forms: ulp)
        at = arm.points(theta[None], cfg.virtual_points())[0]
        assert float((at - torch.tensor(goal, dtype=F64)).norm(dim=-1).max()) < 1e-12, seed
    with pytest.raises(ValueError, match="joint 3 reaches 0 to 0.8 m"):
        scenes.fig14_witness((0.0, 1.0), lengths)  # the old family's outer goals


# -- no threshold from the run it checks: the claims are the same whatever the run --------------


def test_every_new_kind_of_check_claims_the_same_on_any_run(fig8a):
    """Control, comparison and case checks (the generation ones: tests/test_reproduce.py)."""
    fig8c = motion("fig8c")
    one = dataclasses.replace(control_like(fig8c, 7.8, 1.4), reference=control_like(fig8c, 1, 1))
    two = dataclasses.replace(
        control_like(fig8c, 0.3, 2.0, short=0.2),
        reference=one,
        energy=torch.linspace(2.0, 1.0, len(fig8c.energy), dtype=F64),
    )
    runs = {
        "control": (one, two),
        "potentials": tuple(
            rp.Comparison({"fig12a": a, "fig12b": b, "fig12c": c})
            for a, b, c in ((one, two, one), (two, one, two))
        ),
    }
    got = cases.run_cases()
    runs["cases"] = (got, cases.Cases({k: got.reports[v] for k, v in zip("abc", "cab")}))
    checked = 0
    for fig in rp.FIGURES:
        if fig.kind not in runs:
            continue
        a, b = runs[fig.kind]
        for check in fig.checks:
            assert check(a).claim == check(b).claim, (fig.key, check.__name__)
            checked += 1
    assert checked >= 20
