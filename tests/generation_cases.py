"""The 5-link figures' scene and the Lyapunov check of Sec. III-B, for the generation tests.

Not a test module: shared by test_generation and test_stop_rule (test modules never import one
another).
"""

from __future__ import annotations

import torch

from vanet.arms.virtual import VirtualPoint
from vanet.generation import Generator, SolverConfig
from vanet.networks import ExactNetwork
from vanet.planning.fixed_targets import GoalPlanner

THETA0 = torch.full((5,), 0.3, dtype=torch.float64)  # the figures' start (configs/fig8a.yaml)
GOAL = (-0.2, 0.6)
EE = VirtualPoint(5)
NINE = [
    VirtualPoint.midpoint(1),
    VirtualPoint.joint(2),
    VirtualPoint.midpoint(2),
    VirtualPoint.joint(3),
    VirtualPoint.midpoint(3),
    VirtualPoint.joint(4),
    VirtualPoint.midpoint(4),
    VirtualPoint.joint(5),
    VirtualPoint.midpoint(5),
]


def goal_planner(goal=GOAL) -> GoalPlanner:
    return GoalPlanner(goal, weight=1.0, schedule="inverse-distance")


def generate(arm, points, planners, theta0=THETA0, fixed=None, lambda0=None, **solver):
    gen = Generator.from_network(
        ExactNetwork(arm, points), planners, arm.limits(), SolverConfig(**solver), fixed
    )
    return gen.run(theta0, lambda0)


def lyapunov(arm, points, theta0, theta, lam, targets, weights) -> float:
    """V (9) = Σ λ^k E^k + ½|θ(0) - θ|² from the arm's kinematics (θ (m,), λ (n,), plan (n, l))."""
    e = targets - arm.points(theta[None], points)[0]
    d = theta0 - theta
    return float((lam * 0.5 * (weights * e * e).sum(-1)).sum() + 0.5 * d @ d)


def energy(arm, points, traj, i: int, plan: int, b: int = 0) -> float:
    """V at row i of element b with the plan (targets, weights) of row ``plan``."""
    return lyapunov(
        arm,
        points,
        traj.theta[b, 0],
        traj.theta[b, i],
        traj.lam[b, i],
        traj.targets[b, plan],
        traj.weights[b, plan],
    )


def assert_v_monotone_and_limits(arm, points, traj, b: int = 0) -> None:
    limits = arm.limits()
    assert (traj.theta[b] >= limits[:, 0]).all() and (traj.theta[b] <= limits[:, 1]).all()
    for i in range(int(traj.steps[b])):
        # Each accepted step lowers V (9) at the step's plan; W is replanned between steps.
        assert energy(arm, points, traj, i + 1, i, b) <= energy(arm, points, traj, i, i, b)
