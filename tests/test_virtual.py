"""Virtual-arm sets: the concatenated map (2), J_v (13), and the case analysis of Fig. 2."""

from __future__ import annotations

import math

import pytest
import torch

from vanet.arms import PlanarArm
from vanet.arms.virtual import Case, VirtualArmSet, VirtualPoint
from vanet.errors import ArmError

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


# -- the case analysis with pose task coordinates on the iiwa14 (l = 6, 7 joints) --------------

POSE, POS, ORI = (True,) * 6, (True,) * 3 + (False,) * 3, (False,) * 3 + (True,) * 3
HEIGHT = (False, False, True, False, False, False)  # z alone
BENT_IIWA = torch.tensor([0.3, 0.7, -0.4, -1.1, 0.6, 0.9, 0.2], dtype=torch.float64)
EE, ELBOW, WRIST = VirtualPoint(7), VirtualPoint.joint(4), VirtualPoint.joint(6)


@pytest.fixture(scope="module")
def iiwa():
    from vanet.arms.chain import ChainArm

    return ChainArm.from_urdf("iiwa14.urdf", planar=False, orientation=True)


def test_pose_end_effector_on_seven_joints_is_redundant(iiwa):
    report = VirtualArmSet(iiwa, (EE,)).analyse(BENT_IIWA)
    assert report.case is Case.REDUNDANT and (report.rows, report.rank) == (6, 6)
    # the same pose as two subsystems, one for the position and one for the orientation
    split = VirtualArmSet(iiwa, (EE, EE), (POS, ORI)).analyse(BENT_IIWA)
    assert split.case is Case.REDUNDANT and (split.rows, split.rank) == (6, 6)


def test_elbow_position_and_pose_end_effector_are_over_constrained(iiwa):
    report = VirtualArmSet(iiwa, (ELBOW, EE), (POS, POSE)).analyse(BENT_IIWA)
    assert report.case is Case.OVER_CONSTRAINED and report.rows == 9
    assert "3 + 6 task coordinates = 9 > 7 joints" in report.reason


def test_elbow_height_and_pose_end_effector_are_determined(iiwa):
    """3 + 4 joints: the elbow moves with joints 1, 2 only, but the flange pose leaves the swivel."""
    vset = VirtualArmSet.from_weights(iiwa, (ELBOW, EE), [[0, 0, 1.0, 0, 0, 0], [1.0] * 6])
    assert vset.coordinates == (HEIGHT, POSE) and vset.structural_gaps() == []
    report = vset.analyse(BENT_IIWA)
    assert report.case is Case.DETERMINED and (report.rows, report.rank) == (7, 7)


def test_wrist_height_and_pose_end_effector_are_singular_at_every_posture(iiwa, gen):
    """The wrist centre is fixed by the flange's pose: x_w = p − R (0, 0, 0.126 m)."""
    theta = (torch.rand(16, 7, generator=gen, dtype=torch.float64) * 2 - 1) * iiwa.limits()[:, 1]
    pos, rot = iiwa.frames(theta, (WRIST, EE))
    offset = torch.tensor([0.0, 0.0, 0.081 + 0.045], dtype=torch.float64)  # joint 6 -> flange
    torch.testing.assert_close(pos[:, 0], pos[:, 1] - rot[:, 1] @ offset, rtol=0, atol=1e-12)
    report = VirtualArmSet(iiwa, (WRIST, EE), (HEIGHT, POSE)).analyse(BENT_IIWA)
    assert report.case is Case.SINGULAR and (report.rows, report.rank) == (7, 6)
    assert "random postures" in report.reason and "geometry" in report.reason


def test_pose_of_link_5_is_structurally_singular(iiwa):
    """A full pose on link 5 needs 6 joints; only 5 move it (Fig. 2(c) counted per point)."""
    report = VirtualArmSet(iiwa, (VirtualPoint(5, 0.5), EE), (POSE, HEIGHT)).analyse(BENT_IIWA)
    assert report.case is Case.SINGULAR and report.rank < report.rows == 7
    assert "only 5 joint(s) between base and link 5 @ 0.50, fewer than its 6" in report.reason
    twice = VirtualArmSet(iiwa, (EE, EE), (POS, POS)).analyse(BENT_IIWA)
    assert twice.case is Case.SINGULAR and "listed twice" in twice.reason


def test_position_points_count_the_dof_left_by_the_inner_point(planar5):
    """Planar l = 2: a point mid-link 4 leaves link 4 free to turn about it, so the end-effector
    (1 joint further) can still be placed; J_v has full rank (the pairwise rule of l joints
    between two points holds for full frames, l = 3, only)."""
    theta = torch.tensor([0.5, 0.4, 0.3, 0.2, 0.1], dtype=torch.float64)
    vset = VirtualArmSet(planar5, (VirtualPoint(4, 0.5), VirtualPoint(5)))
    assert vset.structural_gaps() == []
    report = vset.analyse(theta)
    assert report.case is Case.REDUNDANT and report.rank == 4


def test_coordinate_masks_are_checked(iiwa):
    with pytest.raises(ArmError, match="expected 1 masks of 6 task coordinates"):
        VirtualArmSet(iiwa, (EE,), (POS[:3],))
    with pytest.raises(ArmError, match="no point controls any task coordinate"):
        VirtualArmSet(iiwa, (EE,), ((False,) * 6,))
    jv = VirtualArmSet(iiwa, (ELBOW, EE), (HEIGHT, POSE)).concatenated_jacobian(BENT_IIWA[None])
    full = VirtualArmSet(iiwa, (ELBOW, EE)).concatenated_jacobian(BENT_IIWA[None])
    torch.testing.assert_close(jv, full[:, [2, 6, 7, 8, 9, 10, 11]], rtol=0, atol=0)  # a selection
