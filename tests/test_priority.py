"""The priority composition (vanet.generation.priority, docs/redundancy.md): required points first,
preferences in their null space, the posture last."""

from __future__ import annotations

import math

import pytest
import torch

from vanet.arms.virtual import VirtualPoint
from vanet.errors import ConfigError
from vanet.generation import Generator, SolverConfig, Status
from vanet.generation.priority import DAMPING
from vanet.networks import ExactNetwork
from vanet.planning.planners import GoalPlanner, HoldPlanner

F64 = torch.float64
THETA0 = torch.full((5,), 0.3, dtype=F64)
HELD = VirtualPoint.joint(3)
EE = VirtualPoint(5)


def generator(arm, goal, composition: str, tol: float = 1e-4, hold: float = 3.0) -> Generator:
    planners = [
        HoldPlanner(weight=hold),
        GoalPlanner(goal, weight=1.0, schedule="inverse-distance"),
    ]
    solver = SolverConfig(composition=composition, tol=tol)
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


def test_a_held_point_that_can_stay_ends_within_the_goal_tolerance(planar5):
    theta0, goals = exact_goals(planar5)
    tol = 1e-4
    traj = generator(planar5, goals, "priority", tol).run(theta0)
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


def test_where_the_point_cannot_stay_the_end_is_the_constrained_optimum(planar5):
    # Joint 3's point p3 starts 1.71 m from G, farther than links 3-5 reach (1.2 m): the nearest
    # p3 from which they reach G lies on the segment to G, 1.2 m from it (and within links 1-2's
    # 0.8 m of the base), so the smallest held error is |G - p3(0)| - 1.2 (closed form).
    goal = torch.tensor([[-1.0, 0.3]], dtype=F64)
    p3 = planar5.points(THETA0[None], [HELD])[0, 0]
    best = float((goal[0] - p3).norm()) - 1.2
    nearest = goal[0] + 1.2 * (p3 - goal[0]) / (p3 - goal[0]).norm()
    assert best > 0.3 and float(nearest.norm()) < 0.8
    tol = 1e-4
    traj = generator(planar5, goal, "priority", tol).run(THETA0[None])
    assert traj.status[0] is Status.CONVERGED
    assert float(traj.error[0, 1]) <= tol
    # The end-effector within tol of G moves the optimum by at most tol (it is 1-Lipschitz in G);
    # at rest the Gauss-Newton step moves the point by at most tol/10: 2 tol covers both.
    assert abs(float(held_error(planar5, traj, THETA0[None])[0]) - best) <= 2 * tol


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
