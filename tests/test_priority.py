"""The priority composition (vanet.generation.priority, docs/redundancy.md): required points first,
preferences in their null space, the posture last."""

from __future__ import annotations

import math

import pytest
import torch

from vanet.arms.virtual import VirtualPoint
from vanet.errors import ConfigError
from vanet.generation import Generator, SolverConfig, Status
from vanet.generation.priority import DAMPING, LEAST_SQUARES_DAMPING, least_squares
from vanet.networks import ExactNetwork
from vanet.planning.field import FieldConfig, Outcome, assess, chord_clearance
from vanet.planning.obstacles import Circle
from vanet.planning.planners import GoalPlanner, HoldPlanner, PotentialFieldPlanner

F64 = torch.float64
THETA0 = torch.full((5,), 0.3, dtype=F64)
HELD = VirtualPoint.joint(3)
EE = VirtualPoint(5)


def generator(
    arm, goal, composition: str, tol: float = 1e-4, hold: float = 3.0, direction="gradient"
) -> Generator:
    planners = [
        HoldPlanner(weight=hold),
        GoalPlanner(goal, weight=1.0, schedule="inverse-distance"),
    ]
    solver = SolverConfig(composition=composition, tol=tol, required_direction=direction)
    return Generator.from_network(ExactNetwork(arm, [HELD, EE]), planners, arm.limits(), solver)


def held_error(arm, traj, theta0) -> torch.Tensor:
    """(B,) final distance of joint 3's point from its start [m]."""
    start = arm.points(theta0, [HELD])[:, 0]
    return (arm.points(traj.final("theta"), [HELD])[:, 0] - start).norm(dim=-1)


def exact_goals(arm) -> tuple[torch.Tensor, torch.Tensor]:
    """Starts (3, 5) and goals (3, 2) whose goal postures keep θ1, θ2: joint 3 can stay exactly."""
    theta0 = torch.stack([THETA0, THETA0 + 0.2, THETA0 - 0.25])
    posture = theta0.clone()
    posture[:, 2:] = torch.tensor([[1.2, -0.6, 0.9], [-0.8, 1.4, 0.3], [0.5, 0.9, 1.6]], dtype=F64)
    return theta0, arm.points(posture, [EE])[:, 0]


DIRECTIONS = ["gradient", "least-squares"]


@pytest.mark.slow
@pytest.mark.parametrize("direction", DIRECTIONS)
def test_a_held_point_that_can_stay_ends_within_the_goal_tolerance(planar5, direction):
    theta0, goals = exact_goals(planar5)
    tol = 1e-4
    traj = generator(planar5, goals, "priority", tol, direction=direction).run(theta0)
    assert all(st is Status.CONVERGED for st in traj.status)
    # The run rests when every subsystem is within tol, or when the composed field's Gauss-Newton
    # step would move no point by more than a tenth of tol: either way the held point, whose
    # constrained optimum is 0 here, ends within tol of it.
    assert float(held_error(planar5, traj, theta0).max()) <= tol
    assert float(traj.error[:, 1].max()) <= tol
    lo, hi = planar5.limits(THETA0).unbind(-1)
    assert bool(((traj.theta >= lo) & (traj.theta <= hi)).all())
    # The paper's weighted sum ends at its compromise instead, where the hold's pull balances the
    # posture term (∝ 1/(λ w)): 8-56 mm here, against the priority's < 0.1 mm.
    paper = generator(planar5, goals, "sum", tol).run(theta0)
    assert float(held_error(planar5, paper, theta0).min()) > 10 * tol


@pytest.mark.parametrize("direction", DIRECTIONS)
def test_where_the_point_cannot_stay_the_end_is_the_constrained_optimum(planar5, direction):
    # Joint 3's point p3 starts 1.71 m from G, farther than links 3-5 reach (1.2 m): the nearest
    # p3 from which they reach G lies on the segment to G, 1.2 m from it (and within links 1-2's
    # 0.8 m of the base), so the smallest held error is |G - p3(0)| - 1.2 (closed form).
    goal = torch.tensor([[-1.0, 0.3]], dtype=F64)
    p3 = planar5.points(THETA0[None], [HELD])[0, 0]
    best = float((goal[0] - p3).norm()) - 1.2
    nearest = goal[0] + 1.2 * (p3 - goal[0]) / (p3 - goal[0]).norm()
    assert best > 0.3 and float(nearest.norm()) < 0.8
    tol = 1e-4
    traj = generator(planar5, goal, "priority", tol, direction=direction).run(THETA0[None])
    assert traj.status[0] is Status.CONVERGED
    assert float(traj.error[0, 1]) <= tol
    # The end-effector within tol of G moves the optimum by at most tol (it is 1-Lipschitz in G);
    # at rest the Gauss-Newton step moves the point by at most tol/10: 2 tol covers both.
    assert abs(float(held_error(planar5, traj, THETA0[None])[0]) - best) <= 2 * tol


@pytest.mark.slow
def test_the_held_error_is_no_worse_than_the_weighted_sums_where_both_reach_the_goal(planar5):
    # The case above: its constrained optimum is best = |G - p3(0)| - 1.2 in closed form.
    goal = torch.tensor([[-1.0, 0.3]], dtype=F64)
    tol = 1e-4
    traj = generator(planar5, goal, "priority", tol).run(THETA0[None])
    assert float(traj.error[0, 1]) <= tol
    # No posture within tol of G holds the point better than best - tol, so the weighted sum,
    # wherever its end-effector is within tol of G too, cannot beat the priority by more than
    # 3 tol: checked at the shipped hold weight (0.1) and at 1.0 (both reach G; the sum's hold
    # of 3.0 would outweigh the goal and stop 0.2 m short of it).
    mine = float(held_error(planar5, traj, THETA0[None])[0])
    for weight in (0.1, 1.0):
        paper = generator(planar5, goal, "sum", tol, hold=weight).run(THETA0[None])
        assert float(paper.error[0, 1]) <= tol
        assert mine <= float(held_error(planar5, paper, THETA0[None])[0]) + 3 * tol


def test_after_its_arrival_the_end_effector_stays_within_tol_while_the_hold_moves(planar5):
    theta0, goals = exact_goals(planar5)
    tol = 1e-4
    traj = generator(planar5, goals, "priority", tol).run(theta0)
    start = planar5.points(theta0, [HELD])[:, 0]
    for b in range(len(goals)):
        e = traj.element(b)
        ee = (e.data["targets"][:, 1] - e.data["points"][:, 1]).norm(dim=-1)
        held = (e.data["points"][:, 0] - start[b]).norm(dim=-1)
        first = int((ee <= tol).nonzero()[0])
        # A step is accepted only where the merit, the required error floored at tol/2, does
        # not grow: once within tol the end-effector stays there.
        assert float(ee[first:].max()) <= tol
        # ... while the lower levels move the held point most of the way after the arrival.
        assert float(held[-1]) < 0.1 * float(held[first])


@pytest.mark.slow
def test_batched_equals_looped(planar5):
    theta0, goals = exact_goals(planar5)
    batch = generator(planar5, goals, "priority").run(theta0)
    for b in range(len(goals)):
        one = generator(planar5, goals[b : b + 1], "priority").run(theta0[b : b + 1])
        assert torch.allclose(one.final("theta"), batch.final("theta")[b : b + 1], atol=1e-12)


def test_priority_needs_an_implicit_integrator_and_the_sum_stays_the_default(planar5):
    assert SolverConfig().composition == "sum"
    goal = torch.tensor([0.5, 0.5], dtype=F64)
    planners = [GoalPlanner(goal, weight=1.0)]
    solver = SolverConfig(composition="priority", integrator="heun")
    with pytest.raises(ConfigError, match="composition: priority"):
        Generator.from_network(ExactNetwork(planar5, [EE]), planners, planar5.limits(), solver)
    with pytest.raises(ConfigError, match="composition"):
        Generator.from_network(
            ExactNetwork(planar5, [EE]), planners, planar5.limits(),
            SolverConfig(composition="lexicographic"),  # type: ignore[arg-type]
        )  # fmt: skip
    assert math.isfinite(DAMPING)
    assert SolverConfig().required_direction == "gradient"
    for wrong, match in (
        (SolverConfig(required_direction="least-squares"), "required_direction: least-squares"),
        (
            SolverConfig(composition="priority", required_direction="newton"),  # type: ignore[arg-type]
            "required_direction: must be one of gradient, least-squares",
        ),
    ):
        with pytest.raises(ConfigError, match=match):
            Generator.from_network(ExactNetwork(planar5, [EE]), planners, planar5.limits(), wrong)


def test_the_least_squares_direction_and_its_stiffness(gen):
    # q = Jᵀ W e and K = Jᵀ W J (W = I) for a 2 x 5 J with singular values 1 and 0.5: the
    # damping μ = 1e-2 tr(K)/m shifts J d off e by at most ~μ/σ_min² (cos >= 0.999).
    J = torch.tensor([[1.0, 0.0, 0.0, 0.0, 0.0], [0.0, 0.5, 0.0, 0.0, 0.0]], dtype=F64)
    rot = torch.linalg.qr(torch.randn(5, 5, generator=gen, dtype=F64))[0]
    J = (J @ rot)[None].expand(6, -1, -1)
    e = torch.randn(6, 2, generator=gen, dtype=F64)
    q = (J.transpose(1, 2) @ e[..., None])[..., 0]
    k = J.transpose(1, 2) @ J
    eye = torch.eye(5, dtype=F64)
    d, stiff = least_squares(q, k, eye)
    kappa = k.diagonal(dim1=-2, dim2=-1).sum(-1) / 5
    shifted = k + (LEAST_SQUARES_DAMPING * kappa)[:, None, None] * eye
    # The same solve written out: rounding only (1e-12 relative leaves room for another LU).
    torch.testing.assert_close(
        d, kappa[:, None] * torch.linalg.solve(shifted, q), rtol=1e-12, atol=0
    )
    torch.testing.assert_close(stiff, kappa[:, None, None] * torch.linalg.solve(shifted, k))
    cos = torch.nn.functional.cosine_similarity((J @ d[..., None])[..., 0], e, dim=-1)
    assert bool((cos >= 0.999).all())
    cos_q = torch.nn.functional.cosine_similarity((J @ q[..., None])[..., 0], e, dim=-1)
    assert bool((cos_q < 0.99).any())  # the gradient itself does not move the point along e
    # An isotropic K = κ I leaves the gradient's size (d = q / (1 + ε)); for an invertible K the
    # implicit step's Newton limit stiff⁻¹ d is the gradient field's K⁻¹ q.
    iso, _ = least_squares(q, 2.0 * eye.expand(6, 5, 5), eye)
    torch.testing.assert_close(iso, q / (1 + LEAST_SQUARES_DAMPING), rtol=1e-12, atol=0)
    a = torch.randn(6, 5, 5, generator=gen, dtype=F64)
    spd = a @ a.transpose(1, 2) + 0.1 * eye
    d, stiff = least_squares(q, spd, eye)
    # float64's default tolerance (1e-7 relative): two solves with condition numbers of 15-104 here
    torch.testing.assert_close(torch.linalg.solve(stiff, d), torch.linalg.solve(spd, q))
    zero = torch.zeros(6, 5, 5, dtype=F64)
    assert all(bool((t == 0).all()) for t in least_squares(q, zero, eye))


def test_the_least_squares_direction_moves_the_end_effector_straight(planar5):
    # Without obstacles the gradient flow sweeps the end-effector round the base (20-45 % of the
    # distance off the straight line here); the least-squares direction is straight to first
    # order, so only the damping and the integrator's error move the rows off it: under 5 %.
    theta0 = torch.tensor([[0.3] * 5, [0.5] * 5, [0.1, 0.4, 0.2, 0.5, 0.3]], dtype=F64)
    goal = torch.tensor([[-0.2, 0.6], [1.0, -0.5], [-1.0, 0.5]], dtype=F64)
    off = {}
    for direction in DIRECTIONS:
        solver = SolverConfig(composition="priority", required_direction=direction, tol=1e-4)
        planners = [GoalPlanner(goal, weight=1.0, schedule="inverse-distance")]
        net = ExactNetwork(planar5, [EE])
        traj = Generator.from_network(net, planners, planar5.limits(), solver).run(theta0)
        assert all(st is Status.CONVERGED for st in traj.status)
        x = planar5.points(traj.theta.reshape(-1, 5), [EE])[:, 0].reshape(3, -1, 2)
        line = goal[:, None] - x[:, :1]
        u = line / line.norm(dim=-1, keepdim=True)
        rel = x - x[:, :1]
        off[direction] = (rel - (rel * u).sum(-1, keepdim=True) * u).norm(dim=-1).amax(-1)
        distance = line[:, 0].norm(dim=-1)
    assert bool((off["gradient"] > 0.2 * distance).all())
    assert bool((off["least-squares"] < 0.05 * distance).all())


#: Fig. 8(c)'s nine virtual end-points, which keep off the obstacles.
KEEP_OFF = [VirtualPoint.midpoint(1)] + [
    p for j in range(2, 6) for p in (VirtualPoint.joint(j), VirtualPoint.midpoint(j))
]


def field_run(arm, theta0, goal, obs, field: FieldConfig, max_steps=2000, direction="gradient"):
    """A priority run from ``theta0`` (1, 5) to ``goal`` (2,) among ``obs`` with Fig. 8(c)'s
    keep-off points and the end-effector's potential field: (run, assessment, chords certified)."""
    planners = [PotentialFieldPlanner(obs, None, field) for _ in KEEP_OFF]
    planners.append(PotentialFieldPlanner(obs, goal[None], field))
    solver = SolverConfig(
        lambda0=10.0, max_steps=max_steps, composition="priority", required_direction=direction
    )
    net = ExactNetwork(arm, [*KEEP_OFF, EE])
    traj = Generator.from_network(net, planners, arm.limits(), solver).run(theta0)
    path = traj.theta  # (1, T, 5)
    joints = arm.joint_positions(path[0])[None]
    reach = arm.lengths().to(F64).flip(0).cumsum(0).flip(0)
    between = chord_clearance(path, arm.joint_positions, reach, obs, 0.0)
    return traj, assess(joints, traj.s, obs, goal, between=between, status=traj.status)


def among_obstacles(arm, offset: float, max_steps: int):
    """A run from θ(0) = 0.3 rad to G = (-0.2, 1.6) with a 0.1 m circle at the straight path's
    middle moved ``offset`` [m] along its normal; the field's influence 0.15 m: (run, assessment)."""
    theta0 = THETA0[None]
    x0 = arm.points(theta0, [EE])[0, 0]
    goal = torch.tensor([-0.2, 1.6], dtype=F64)
    line = goal - x0
    normal = torch.stack((-line[1], line[0])) / line.norm()
    obs = [Circle(tuple(map(float, 0.5 * (x0 + goal) + offset * normal)), 0.1)]
    field = FieldConfig(influence=0.15, gain=3.0, step=0.05)
    return field_run(arm, theta0, goal, obs, field, max_steps)


def test_among_obstacles_the_keep_off_points_come_first_and_nothing_collides(planar5):
    # The circle beside the path (0.2 m off it) comes within the field's influence of the arm:
    # the keep-off level acts, and the end-effector still reaches G.
    traj, verdict = among_obstacles(planar5, -0.2, 2000)
    assert traj.status[0] is Status.CONVERGED
    assert verdict.outcome[0] is Outcome.REACHED
    assert 0 < float(verdict.min_clearance[0]) < 0.15
    assert float(verdict.between.min()) > 0


@pytest.mark.slow
def test_a_circle_across_the_path_is_never_reported_as_reached(planar5):
    # The circle on the straight path: the potential field has its local minimum in front of it.
    # Whatever the run does within its steps, no link enters the circle (rows and the certified
    # chords between them) and a run that ends short of G is not called converged.
    traj, verdict = among_obstacles(planar5, 0.0, 300)
    assert float(verdict.min_clearance[0]) > 0 and float(verdict.between.min()) > 0
    reached = float(verdict.goal_error[0]) <= SolverConfig().tol
    assert (traj.status[0] is Status.CONVERGED) == reached
    assert (verdict.outcome[0] is Outcome.REACHED) == reached


#: A scene of the redundancy benchmark's held-out planar clutter (element 3): one circle across
#: the straight path. With the paper's field the end-effector passes the circle on its far side
#: from the base and stops above it, the links below (docs/redundancy.md).
TRAP_THETA0 = torch.tensor([0.5418, 0.2156, 0.2786, 0.4534, 0.1145], dtype=F64)
TRAP_GOAL = torch.tensor([-0.1437, 0.9791], dtype=F64)
TRAP = [Circle((0.3642, 1.3603), 0.1023)]


def trap_run(arm, field: FieldConfig, direction: str = "gradient"):
    """The trap scene with ``field`` (influence 0.2 m, gain 3): (run, assessment)."""
    return field_run(arm, TRAP_THETA0[None], TRAP_GOAL, TRAP, field, direction=direction)


@pytest.mark.parametrize("direction", DIRECTIONS)
def test_the_circulation_escapes_a_trap_without_collision(planar5, direction):
    field = FieldConfig(influence=0.2, gain=3.0, step=0.05, circulation=1.0)
    traj, verdict = trap_run(planar5, field, direction=direction)
    assert verdict.outcome[0] is Outcome.REACHED and traj.status[0] is Status.CONVERGED
    assert float(verdict.min_clearance[0]) > 0 and float(verdict.between.min()) > 0


@pytest.mark.slow
def test_the_paper_field_stays_trapped_there_and_says_so(planar5):
    traj, verdict = trap_run(planar5, FieldConfig(influence=0.2, gain=3.0, step=0.05))
    assert float(verdict.goal_error[0]) > 0.1  # the trap the options above escape
    assert verdict.outcome[0] is not Outcome.REACHED and traj.status[0] is not Status.CONVERGED
    assert float(verdict.min_clearance[0]) > 0 and float(verdict.between.min()) > 0
