"""The registry: every figure of the paper, its setting and claim quoted, its config and checks.

The quotes are verbatim (fragments of one passage joined by " … "; ``tests/test_reproduce.py``
checks them against the paper's text and a committed checksum). A figure's checks are the claims
of its paragraph; a check the paragraph does not make is marked ``beyond`` and does not enter the
verdict.
"""

from __future__ import annotations

from collections.abc import Iterable

from vanet.app.reproduce.cases import case_is
from vanet.app.reproduce.checks import (
    beyond,
    both_learn,
    displacement_smallest_with_q2,
    every_joint_turns,
    fixed_joints_hold,
    h_never_rises,
    joint3_passes_minus_pi,
    limits_hold,
    links_never_overlap,
    manipulability_dips_at_minus_pi,
    manipulability_largest_with_q3,
    moves_toward_goal,
    nearer_base_than_reference,
    no_collision,
    postures_differ,
    reaches,
    recursive_learns_faster,
    trajectories_differ,
    virtual_points_toward_base,
    virtual_points_toward_goal,
    weights_converge,
    winds_around_base,
)
from vanet.app.reproduce.figures import Family, Figure, Sweep, multiplier, virtual_weight
from vanet.errors import OptionError

#: The scene families: the quick run keeps the cheap generation families of Figs. 8 and 9 (their
#: first scenes) and leaves out those of Figs. 10 and 14. Their sizes keep the full run under 15
#: minutes on 2 shared cores (benchmarks/results/reproduce.md): 100 scenes of Figs. 8 and 9 cost
#: seconds, a scene of Fig. 10 (obstacles) or Fig. 14 (dynamics) about 100 times more.
FIG8 = Family("fig8", size=100, quick=4)
FIG10 = Family("fig10", size=10, quick=0)
FIG14 = Family("fig14", size=20, quick=0)

#: μ's law (40)-(42) over (γ_max, α₀ = α/γ'(q)), q(0) = 0.1.
MU_GRID = tuple((g, a) for g in (5.0, 50.0, 200.0) for a in (1e-7, 1e-3, 1e-1, 1.0))
#: Fig. 12's μ: the rule's (50, 1) (docs/control.md, "The μ rule of Sec. IV").
MU_SWEEP = Sweep("μ law (γ_max, α/γ′(q)), q(0) = 0.1", MU_GRID, multiplier, rule=(50.0, 1.0))
#: Fig. 14's μ: the paper's printed (50, 1e-7); with Q1 μ does not act on the motion.
MU_SWEEP_14 = Sweep("μ law (γ_max, α/γ′(q)), q(0) = 0.1", MU_GRID, multiplier, rule=(50.0, 1e-7))


def _weight_sweep(target: str, section: int, quick: tuple = ()) -> Sweep:
    """The weight of the virtual points that hold or go to the base (Figs. 8(c), 8(d), 14(c)).

    The rule's weight is a tenth of the end-effector's: Sec. III's 0.1 (of w = 1) and Sec. IV's
    20 N/m (of 200 N/m). The quick run sweeps only Fig. 8(d) at the rule's
    value (a check of the table, at the cost of one run): Fig. 8(c) at a larger weight stops short
    only after the solver's 2000 steps.
    """
    setting = f"weight w of every {target} point"
    if section == 3:
        return Sweep(setting, (0.01, 0.03, 0.1, 0.3, 1.0), virtual_weight, quick, 0.1)
    return Sweep(f"{setting} [N/m]", (1.0, 3.0, 10.0, 20.0, 100.0), virtual_weight, (), 20.0)


_FIG8_REACH = (
    "Fig. 8 shows that all actual end-effectors can reach to the goal, while generated "
    "trajectories and also final postures are quite different."
)
_FIG10_SETTING = (
    "Fig. 10 shows examples of obstacle avoidance where three obstacles are placed in the task "
    "space. … Fig. 10(a) shows a case where all joints work normally, while Fig. 10(b) and (c) "
    "show the cases where a few joints are fixed."
)
_FIG10_CLAIM = "In all cases, the actual end-effectors can reach the goal without any collision."
_FIG12_SETTING = (
    "In Fig. 12, the initial and desired positions of the endeffector are set as "
    "$X_{s}=[1.0,0.0]^{T} \\mathrm{~m}$ and $X_{v}^{*}=[0.0,1.5]^{T}$ m , respectively"
)
_FIG12BC_CLAIM = (
    "On the other hand, in Fig. 12(b) and (c), the end-effector reached to the goal point without "
    "such a overlapping"
)
_FIG14_VIRTUAL = (
    "In Fig. 14(b), we use nine virtual arms $(n=10)$, the endpoints of which are on a middle "
    "point of each link and on each joint except the first joint."
)
EE = "end-effector"

#: The paper's figures, in the paper's order.
FIGURES: tuple[Figure, ...] = (
    Figure(
        "fig2",
        "Fig. 2",
        "cases",
        "In Fig. 2, the actual arm is a seven-joint planar arm ( $m=7$ ), and the dimension of the "
        "task space includes two translations and one rotation $(l=3)$.",
        "Locating a virtual end-point on the fourth link as shown in Fig. 2(a), the desired "
        "concatenated virtual end-point position $X_{v}$ in (2) has six elements. Then the actual "
        "arm still has redundant joint degrees of freedom since $m=7$. Therefore, the kinematic "
        "equation (2) is underconstrained. … In Fig. 2(b), five virtual arms are located. The "
        "desired virtual end-point position has 18 elements, so that the manipulator is "
        "over-constrained. … On the other hand, Fig. 2(c) shows a singular case where a virtual "
        "arm has its end-point on the sixth link. … In this case, however, since there is only "
        "one joint between the actual and virtual end-points, it is impossible to control the "
        "positions of both the actual and virtual end-point at the same time.",
        (case_is("a"), case_is("b"), case_is("c")),
    ),
    Figure(
        "fig6",
        "Fig. 6",
        "train",
        "Initial values of the synaptic weights are randomly chosen from $[0.0,1.0]$ and the same "
        "learning rate $1.0 \\times 10^{-5}$ is adopted for both networks.",
        "From Fig. 6, both of the network models can learn arm kinematics and the learning speed "
        "of the network of Fig. 5(b) is faster than the other because of its highly customized "
        "structure. It should be noted that all synaptic weights modified through learning "
        "converged to the corresponding link length li after 100 learning iterations.",
        (both_learn, recursive_learns_faster, weights_converge),
        config="fig6.yaml",
        alternative="fig6_lr1e-4.yaml",
    ),
    Figure(
        "fig8a",
        "Fig. 8(a)",
        "generate",
        "In Fig. 8(a), the desired position for the actual end-point is shown as $G$ and no "
        "virtual arm is used.",
        f"{_FIG8_REACH} In Fig. 8(a), the actual end-effector moves … toward a goal by rotating "
        "all joints.",
        (reaches(EE), every_joint_turns),
        config="fig8a.yaml",
        family=FIG8,
        learned=True,
    ),
    Figure(
        "fig8b",
        "Fig. 8(b)",
        "generate",
        "In Fig. 8(b), using a virtual arm which has its end-point on the third joint of the "
        "manipulator $(n=2)$, both the desired positions of the actual and virtual end-points are "
        "the same goal $G$.",
        "In Fig. 8(b), not only the actual end-effector but also the third joint move toward the "
        "same goal.",
        (reaches(EE), moves_toward_goal("joint 3"), beyond(reaches("joint 3"))),
        config="fig8b.yaml",
        family=FIG8,
        learned=True,
    ),
    Figure(
        "fig8c",
        "Fig. 8(c)",
        "generate",
        "Also, in Fig. 8(c), nine virtual arms $(n=10)$ are used, each end-point of which is on "
        "the middle point of each link and on each joint except for the first joint. The desired "
        "position for each virtual end-point is set to the corresponding initial position.",
        f"{_FIG8_REACH} … although the virtual end-points try to keep their initial positions, "
        "the virtual end-points move to the direction to the goal because they are pulled by the "
        "actual end-effector as seen in Fig. 8(c).",
        (reaches(EE), virtual_points_toward_goal),
        config="fig8c.yaml",
        family=FIG8,
        sweeps=(_weight_sweep("hold", 3),),
        learned=True,
    ),
    Figure(
        "fig8d",
        "Fig. 8(d)",
        "generate",
        "In Fig. 8(d), the same virtual arms as Fig. 8(c) are used and the base position of the "
        "manipulator is specified as the desired position to each virtual end-points except for "
        "the actual arm.",
        "Also the actual endeffector arrives at the goal in Fig. 8(d) with the posture that seems "
        "to be winding around the manipulator base since all virtual end-points move toward it.",
        (
            reaches(EE),
            virtual_points_toward_base,
            winds_around_base,
            beyond(nearer_base_than_reference),
        ),
        config="fig8d.yaml",
        reference="fig8a",
        family=FIG8,
        sweeps=(_weight_sweep("base", 3, quick=(0.1,)),),
        learned=True,
    ),
    Figure(
        "fig8",
        "Fig. 8",
        "postures",
        "In all cases, each joint angle is restricted in the range $\\left|\\theta_{j}\\right| \\leq "
        "\\pi \\mathrm{rad}$, and the weighting matrix $W^{i}$ is set as inversely proportional to a "
        "distance between the current and desired positions of the actual end-effector [9].",
        _FIG8_REACH,
        (postures_differ, trajectories_differ),
        uses=("fig8a", "fig8b", "fig8c", "fig8d"),
        family=FIG8,
    ),
    Figure(
        "fig9",
        "Fig. 9",
        "generate",
        "Fig. 9 shows a simulation result under the same condition as Fig. 8(a) except for a "
        "different restricted range of the fourth joint angle $\\left|\\theta_{4}\\right| \\leq "
        "\\pi / 6 \\mathrm{rad}$ and the fifth joint angle $\\left|\\theta_{5}\\right| \\leq \\pi "
        "/ 9 \\mathrm{rad}$.",
        "It can be seen that, keeping the joint angles in the corresponding restricted ranges, "
        "the actual end-effector can reach to the goal using redundant degrees of freedom.",
        (reaches(EE), limits_hold),
        config="fig9.yaml",
        family=FIG8,
        learned=True,
    ),
    Figure(
        "fig10a",
        "Fig. 10(a)",
        "generate",
        _FIG10_SETTING + " … (a) all joints can work normally",
        _FIG10_CLAIM,
        (reaches(EE), no_collision),
        config="fig10a.yaml",
        family=FIG10,
        learned=True,
    ),
    Figure(
        "fig10b",
        "Fig. 10(b)",
        "generate",
        _FIG10_SETTING + " … (b) the first joint is fixed",
        _FIG10_CLAIM,
        (reaches(EE), no_collision, fixed_joints_hold),
        config="fig10b.yaml",
        family=FIG10,
        learned=True,
    ),
    Figure(
        "fig10c",
        "Fig. 10(c)",
        "generate",
        _FIG10_SETTING + " … (c) the first and second joints are fixed",
        _FIG10_CLAIM,
        (reaches(EE), no_collision, fixed_joints_hold),
        config="fig10c.yaml",
        family=FIG10,
        learned=True,
    ),
    Figure(
        "fig12a",
        "Fig. 12(a)",
        "control",
        _FIG12_SETTING + " … Since $\\partial Q_{1}(\\theta) / \\partial \\theta=0$, Fig. 12(a) "
        "is equivalent to the feedback control method by Takegaki and Arimoto [13].",
        "In Fig. 12(a), the third joint rotated largely. As s result, the second and third links "
        "were overlapped.",
        (joint3_passes_minus_pi, reaches(EE), h_never_rises),
        config="fig12a.yaml",
    ),
    Figure(
        "fig12b",
        "Fig. 12(b)",
        "control",
        _FIG12_SETTING + " … in Fig. 12(b), where $\\varepsilon_{1}=\\varepsilon_{2}=1.0$.",
        _FIG12BC_CLAIM,
        (reaches(EE), links_never_overlap, h_never_rises),
        config="fig12b.yaml",
        sweeps=(MU_SWEEP,),
    ),
    Figure(
        "fig12c",
        "Fig. 12(c)",
        "control",
        _FIG12_SETTING + " … On the other hand, Fig. 12(c) shows a simulation result using the "
        "manipulability measure [4] as the potential function",
        _FIG12BC_CLAIM,
        (reaches(EE), links_never_overlap, h_never_rises),
        config="fig12c.yaml",
        sweeps=(MU_SWEEP,),
    ),
    Figure(
        "fig13",
        "Fig. 13",
        "potentials",
        "Fig. 13 shows time changes of the squared sum of the joint displacement and the … "
        "manipulability measure (the first term on the right side of (47) and (48), respectively).",
        "since rotating largely some specific joints cause decreasing the squared sum of the joint "
        "displacement of (47) and the manipulability measure of (48) is also decreasing near "
        "$\\theta=-\\pi$ rad, that is, at the position overlapping of the second and third links.",
        (
            displacement_smallest_with_q2,
            manipulability_largest_with_q3,
            manipulability_dips_at_minus_pi,
        ),
        uses=("fig12a", "fig12b", "fig12c"),
    ),
    Figure(
        "fig14a",
        "Fig. 14(a)",
        "control",
        "Fig. 14(a) shows a simulation result using a virtual arm $(n=2)$, the end-effector of "
        "which is on the third joint of the manipulator. Both the desired positions of the actual "
        "and virtual end-effectors are given as the same goal as shown in the figure.",
        "From Fig. 14(a), it can be seen that the virtual end-point as well as the actual "
        "end-effector reaches at the goal point.",
        (reaches("joint 3", EE), h_never_rises),
        config="fig14a.yaml",
        family=FIG14,
        sweeps=(MU_SWEEP_14,),
        learned=True,
    ),
    Figure(
        "fig14b",
        "Fig. 14(b)",
        "control",
        _FIG14_VIRTUAL + " The desired position for the actual arm is given by the goal point "
        "shown in the figure, and each desired position for virtual end-point is set to the "
        "corresponding initial position.",
        "Although the virtual end-points try to keep their initial positions, the virtual "
        "end-points move to the directions of the goal, since they are pulled by the actual "
        "end-effector as seen in the figure.",
        (
            virtual_points_toward_goal,
            moves_toward_goal(EE),
            h_never_rises,
            beyond(reaches(EE)),
        ),
        config="fig14b.yaml",
        family=FIG14,
        learned=True,
    ),
    Figure(
        "fig14c",
        "Fig. 14(c)",
        "control",
        "On the other hand, in Fig. 14(c), the same virtual arms as Fig. 14(b) except for their "
        "desired positions of the end-point are used. The desired position of each virtual "
        "end-point is given as the base position of the manipulator.",
        "While the actual endeffector reaches to the goal, the virtual end-points move in the "
        "direction of the base of the manipulator.",
        (
            reaches(EE),
            virtual_points_toward_base,
            h_never_rises,
            beyond(nearer_base_than_reference),
        ),
        config="fig14c.yaml",
        reference="fig14b",
        family=FIG14,
        sweeps=(_weight_sweep("base", 4),),
        learned=True,
    ),
)


def select(only: Iterable[str] = ()) -> tuple[Figure, ...]:
    """The figures whose keys start with any of ``only`` (all if empty), with those they need.

    Raises:
        OptionError: A name that matches no figure (option ``only``).
    """
    names = [n.strip() for item in only for n in item.split(",") if n.strip()]
    keys = {f.key for f in FIGURES}
    for n in names:
        if not any(k.startswith(n) for k in keys):
            listed = ", ".join(f.key for f in FIGURES)
            raise OptionError("only", "", f"no figure {n!r} (figures: {listed})")
    chosen = {f.key for f in FIGURES if not names or any(f.key.startswith(n) for n in names)}
    for f in reversed(FIGURES):  # a figure's needs come before it
        if f.key in chosen:
            chosen.update(f.needs)
    return tuple(f for f in FIGURES if f.key in chosen)
