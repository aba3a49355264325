"""Where vanet departs from the printed text, and the one rule for what the paper leaves open.

Both tables open the report (``docs/reproduction.md``): a reader who holds a figure against the
paper sees first every place where vanet does not do what is printed, why, and what changes without
it; then the settings the paper shows only in its missing figures (or not at all), each chosen once
for every figure that needs it.
"""

from __future__ import annotations

import dataclasses


@dataclasses.dataclass(frozen=True)
class Deviation:
    """One departure from the printed text.

    Attributes:
        printed: What the paper prints (with the equation or the place).
        vanet: What vanet does instead.
        why: Why.
        without: What changes without it (where it is measured).
    """

    printed: str
    vanet: str
    why: str
    without: str


@dataclasses.dataclass(frozen=True)
class Rule:
    """One setting the paper leaves open, chosen once.

    Attributes:
        setting: The setting.
        value: vanet's choice.
        figures: Where it applies.
        why: Why this value (and where its sensitivity is shown).
    """

    setting: str
    value: str
    figures: str
    why: str


DEVIATIONS: tuple[Deviation, ...] = (
    Deviation(
        'Sec. III-B: V "decreases monotonically until |δ| = 0": the motion ends at the '
        "equilibrium of the whole system",
        "the run goes on to the flow's rest (`solver.stop: rest`): every subsystem at its target "
        "(ΣE → 0, λ → ∞), A → ∞ in finite s, or δ ≈ 0, capped at 2 000 steps; once every point "
        "is at its target the self-motion toward the posture nearest θ(0) is not followed",
        "with λW → ∞ the steps cannot follow that self-motion at a reasonable cost (Fig. 8(a): "
        "14 516 steps); the early stop at the required points' arrival is vanet's option "
        "(`solver.stop: goal`)",
        "with the early stop Figs. 8(c), 8(d) end when the end-effector arrives: 8(d)'s virtual "
        "points end 0.12 m farther from the base on average and its posture does not wind "
        "(docs/generation.md §3)",
    ),
    Deviation(
        "(5): A = (½|ΔᵀΛ|² + ½|δ||d|) / |pᵀḡ|²",
        "ḡ′ in the denominator and |δ||d| in the numerator (`solver.gain: quadratic`; "
        "`linear` gives (11)'s rate)",
        "with the print, V (9) is not a Lyapunov function: its rate has the sign of "
        "−λ²|δ|² + |δ||d|",
        "V can rise along the motion (docs/generation.md §2)",
    ),
    Deviation(
        "Sec. III-C.2: W^i ∝ 1/|distance of the actual end-effector|",
        "each goal point's own W ∝ 1/its distance, floored at 10 µm; virtual points that hold "
        "or go to the base keep a constant weight",
        "a factor common to every W^i leaves the priorities unchanged; the floor keeps the error "
        "smooth at the goal",
        "the end-effector stops short in the over-constrained Figs. 8(c), 8(d); without the floor "
        "an explicit integrator chatters at the goal (docs/generation.md §3)",
    ),
    Deviation(
        "(22)/(23): l_i cos(Σ_{k=1}^{j} θ_k) with a free index j",
        "Σ_{k=1}^{i} θ_k",
        "the term of link i has the angle of link i, as in (20)/(21)",
        "the equations are undefined",
    ),
    Deviation(
        "Fig. 6: learning rate 1.0 × 10⁻⁵, no momentum printed",
        "momentum 0.9 (`configs/fig6.yaml`); the ×10 rate without momentum is shipped too "
        "(`configs/fig6_lr1e-4.yaml`)",
        "the printed rate alone cannot converge the weights in 100 iterations under any reading; "
        "the two fixes have the same effective step lr/(1 − β) and the paper cannot tell them apart",
        "after 100 iterations the weights are up to 0.09 m (5(a)) and 6 mm (5(b)) off "
        "(docs/training.md)",
    ),
    Deviation(
        "Fig. 6: updates per pattern (the error back-propagation of the time)",
        "mini-batches of 125 of the 3125 postures, gradient summed",
        "speed: 2 500 steps instead of 312 500",
        "nothing measurable: 5(a) first reaches 1 mm at iteration 62 per pattern, 61 in "
        "mini-batches (docs/training.md)",
    ),
    Deviation(
        "(37): bracket [−∂E/∂θ + nμ ∂Q/∂θ]",
        "[+∂E/∂θ + nμ ∂Q/∂θ] = [−δ + nμ ∂Q/∂θ] in the derivation; the law (31)-(33) is as printed",
        "with the printed sign the δ terms add instead of cancel and (39) does not follow",
        "nothing in the motion; the derivation of (43) fails (docs/control.md)",
    ),
    Deviation(
        "(42): γ′(q) < 0",
        "γ′(q) = γ_max σ(1 − σ) > 0",
        "(41) is increasing; with γ′ < 0 (42)'s own q̇ < 0 would fail",
        "μ grows and H rises, against (43)",
    ),
    Deviation(
        'Sec. IV-D.2: α = 10⁻⁷ γ′(q), with α "a positive constant" in (42)',
        "a(q) = α₀ γ′(q), so q̇ = −α₀|δ|/Q (`multiplier.scaled: true`)",
        "the printed setting makes α a function of q; (43) holds with a(q)",
        "with a constant α the law is singular as μ → 0 and the run diverges (`scaled: false`, "
        "docs/control.md)",
    ),
    Deviation(
        "Fig. 12's μ law: not printed (\"shown in the figure\"); Fig. 14's α = 10⁻⁷ γ′(q)",
        "for Fig. 12 α₀ = 1 (q̇ = −|δ|/Q), γ_max = 50 and q(0) = 0.1 as in Fig. 14; Fig. 14 "
        "keeps its printed α₀ = 10⁻⁷",
        'no posture at X* is an equilibrium of (38) with Q2 or Q3 for μ > 0, so "reached to the '
        "goal point\" needs μ spent; (42)'s tail bound asks for α₀ of order 1 (docs/control.md)",
        "with Fig. 14's α₀ = 10⁻⁷ μ stays 26.2 and the arm rests 66 mm (12(b)) and 115 mm (12(c)) "
        "from X*; the sensitivity tables of Figs. 12(b), 12(c), 14(a)",
    ),
    Deviation(
        "the weights of the points that hold or go to the base: not printed",
        "a tenth of the end-effector's weight in both sections: w = 0.1 against the "
        "end-effector's w = 1 (Sec. III), 20 N/m against 200 N/m (Sec. IV)",
        'Sec. III-A: "weighting coefficients ... can be set to larger values ... in order to give '
        'priority"; one factor for every figure, not tuned per figure',
        "the sensitivity tables of Figs. 8(c), 8(d), 14(c): a larger weight holds the "
        "end-effector off G, a smaller one lets the preferences move less",
    ),
    Deviation(
        "Sec. IV: the plant (27), with no joint stops",
        "no stops (`control.stops: null`) in every figure; stops at the joint limits are vanet's "
        "option (`control.stops: {}`)",
        "the paper's plant has none",
        "with stops on, Fig. 12(a)'s joint 3 would rest against its stop at −π instead of "
        "passing it (docs/control.md)",
    ),
    Deviation(
        '(48) maximised "by changing the sign of the term ∂Q/∂θ"',
        "the positive potential Q = w̄ + ε3 − √det(J Jᵀ): the same (flipped) torque",
        "flipping the sign alone leaves Ḣ with a term of no sign",
        "the torque is the same; H as printed can rise (docs/control.md)",
    ),
)

RULES: tuple[Rule, ...] = (
    Rule(
        "μ = γ(q) (40)-(42)",
        "γ_max = 50, q(0) = 0.1; α = α₀ γ′(q) with α₀ = 10⁻⁷ (Fig. 14, printed) and α₀ = 1 "
        "(Fig. 12, not printed)",
        "Figs. 12(a)-(c), 14(a)-(c)",
        "the paper's values where it prints them; for Fig. 12 μ must be spent at X* "
        '(docs/control.md, "The μ rule of Sec. IV", written before the runs); sensitivity over '
        "(γ_max, α₀) in Figs. 12(b), 12(c), 14(a)",
    ),
    Rule(
        "plant",
        "M θ̈ + h + G = τ (27), no joint stops (`stops: null`)",
        "Sec. IV",
        "the paper's plant; stops at the joint limits are vanet's option (`control.stops`)",
    ),
    Rule(
        "plane",
        "vertical, gravity compensated (Σ G^i = G, G^i = G/n)",
        "Sec. IV",
        "the closed loop (38) does not depend on gravity (tests/test_control.py)",
    ),
    Rule(
        "end of a run",
        "at rest (max|θ̇_j| < 10⁻⁴ rad/s and |δ| < 10⁻⁴ N m, the equilibrium of (43)) or "
        "t = 30 s; dopri5 at rtol 10⁻⁶",
        "Sec. IV",
        "the paper runs to the equilibrium; 30 s is 34 times the slowest time constant of "
        "Fig. 12's gains (the generalised eigenvalues of B and Jᵀ W J: 0.9 s at the goal); "
        "Fig. 14's weakly held virtual points make a slow mode, so Figs. 14(b), 14(c) may end "
        "still creeping: each figure reports its rest point (δ = 0 from the last sample) beside "
        "where the run ended",
    ),
    Rule(
        "Fig. 14's gains",
        "W = 200 N/m for points with a goal, 20 N/m for points that hold or go to the base; "
        "B = diag(8, 6, 4, 2.5, 1) for the end-effector, diag(0.5, 0.4, 0.3, 0.2, 0.1) for the "
        "virtual points; Q1 = 1",
        "Figs. 14(a)-(c)",
        "the end-effector's priority over the virtual points (Sec. III-A): a tenth, as Sec. III's "
        "preferences; sensitivity over the virtual weight in Fig. 14(c)",
    ),
    Rule(
        "Sec. III's weights",
        "points with a goal: w = 1 with the 1/distance schedule; points that hold or go to the "
        "base: constant w = 0.1",
        "Figs. 8-10",
        "the paper's schedule for goals, a tenth of it for the preferences; sensitivity over w in "
        "Figs. 8(c), 8(d)",
    ),
    Rule(
        "scenes",
        "Sec. III: θ(0) = 0.3 rad at every joint, G = (−0.2, 0.6) m; Fig. 14: "
        "θ(0) = (−0.5, 0.4, 0.4, 0.4, 0.4) rad, G = (0.3, 0.6) m; Fig. 10: three circles across "
        "Fig. 8(a)'s path",
        "Figs. 8-10, 14",
        "not printed; each claim is also tested on a family of random scenes of the same kind "
        "(vanet.app.reproduce.scenes)",
    ),
    Rule(
        "generation solver",
        "η = 1, λ(0) = 10, linearly implicit Euler; a point is at its target within 0.1 mm; the "
        "run ends at the flow's rest (`solver.stop: rest`) or after 2 000 steps",
        "Figs. 8-10",
        'docs/generation.md (§3, "Where a run ends")',
    ),
    Rule(
        "training",
        "Fig. 6: momentum 0.9, mini-batches of 125, seed 0; Fig. 3: two hidden layers of 64, "
        "Adam lr 10⁻², 300 iterations",
        "Fig. 6, the learned-kinematics tables",
        "docs/training.md",
    ),
)
