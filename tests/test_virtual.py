"""Virtual-arm sets: the concatenated map (2), J_v (13), and the case analysis of Fig. 2."""

from __future__ import annotations

import math

import pytest
import torch

from vanet.arms import PlanarArm
from vanet.errors import ArmError
from vanet.virtual import Case, VirtualArmSet, VirtualPoint

ARM7 = PlanarArm.uniform(7, 0.3, orientation=True)  # Fig. 2: seven-joint planar arm, l = 3
BENT7 = torch.tensor([0.3, -0.5, 0.7, 0.4, -0.6, 0.5, 0.2], dtype=torch.float64)


def fig8_points(n: int) -> tuple[VirtualPoint, ...]:
    """Fig. 8(b): joint 3 + end-effector (n = 2); 8(c)/(d): midpoints + joints 2-5 + end (n = 10)."""
    if n == 2:
        return (VirtualPoint.joint(3), VirtualPoint(5))
    mids = tuple(VirtualPoint.midpoint(k) for k in range(1, 6))
    joints = tuple(VirtualPoint.joint(j) for j in range(2, 6))
    return mids + joints + (VirtualPoint(5),)


def test_fig2a_point_on_fourth_link_is_redundant():
    report = VirtualArmSet(ARM7, (VirtualPoint(4, 0.5), VirtualPoint(7))).analyse(BENT7)
    assert report.case is Case.REDUNDANT
    assert (report.rows, report.joints, report.rank) == (6, 7, 6)
    assert "redundant" in report.reason


def test_fig2b_five_virtual_arms_are_over_constrained():
    points = tuple(VirtualPoint(k, 0.5) for k in (2, 3, 4, 5, 6)) + (VirtualPoint(7),)
    report = VirtualArmSet(ARM7, points).analyse(BENT7)
    assert report.case is Case.OVER_CONSTRAINED
    assert report.rows == 18  # "the desired virtual end-point position has 18 elements"
    assert "18 > 7" in report.reason


def test_fig2c_point_on_sixth_link_is_singular():
    report = VirtualArmSet(ARM7, (VirtualPoint(6, 0.5), VirtualPoint(7))).analyse(BENT7)
    assert report.case is Case.SINGULAR
    assert report.rank < report.rows  # the structural rule agrees with the rank of J_v
    assert "only 1 joint(s) between link 6 @ 0.50 and end-effector" in report.reason


def test_fig8_sets_on_the_five_link_arm(planar5):
    theta = torch.tensor([0.5, 0.4, 0.3, 0.2, 0.1], dtype=torch.float64)
    assert VirtualArmSet(planar5, (VirtualPoint(5),)).analyse(theta).case is Case.REDUNDANT
    assert VirtualArmSet(planar5, fig8_points(2)).analyse(theta).case is Case.REDUNDANT
    report = VirtualArmSet(planar5, fig8_points(10)).analyse(theta)
    assert report.case is Case.OVER_CONSTRAINED and report.rows == 20


def test_rank_loss_at_a_stretched_posture_is_singular(planar5):
    straight = torch.zeros(5, dtype=torch.float64)
    report = VirtualArmSet(planar5, (VirtualPoint(5),)).analyse(straight)
    assert report.case is Case.SINGULAR and report.rank == 1
    assert "kinematic singularity" in report.reason


def test_joint_point_counts_joints_between_correctly(planar5):
    # joint 5 (end of link 4) and the end-effector have only joint 5 between them: singular
    vset = VirtualArmSet(planar5, (VirtualPoint.joint(5), VirtualPoint(5)))
    assert vset.analyse(torch.full((5,), 0.3, dtype=torch.float64)).case is Case.SINGULAR
    # exactly determined: 2 points x 2 coordinates on a 4-link arm with 2 joints per gap
    arm4 = PlanarArm.uniform(4, 0.5)
    report = VirtualArmSet(arm4, (VirtualPoint.joint(3), VirtualPoint(4))).analyse(
        torch.full((4,), 0.4, dtype=torch.float64)
    )
    assert report.case is Case.DETERMINED


def test_concatenated_map_and_jacobian(planar5):
    vset = VirtualArmSet(planar5, fig8_points(10))
    theta = torch.rand(3, 5, dtype=torch.float64) * math.pi
    x = vset.forward(theta)
    assert x.shape == (3, 10, 2)
    jv = vset.concatenated_jacobian(theta)
    assert jv.shape == (3, 20, 5)
    for b in range(3):  # J_v = d(X_v flattened)/dθ
        auto = torch.autograd.functional.jacobian(
            lambda t: vset.forward(t[None]).reshape(-1), theta[b]
        )
        torch.testing.assert_close(jv[b], auto, rtol=0, atol=1e-13)  # rounding only


def test_point_outside_the_chain_is_refused(planar5):
    with pytest.raises(ArmError, match="link 6 is outside the 5-link chain"):
        VirtualArmSet(planar5, (VirtualPoint(6),))
    with pytest.raises(ArmError, match="joint 1 is fixed at the base"):
        VirtualPoint.joint(1)
