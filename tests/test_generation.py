"""Trajectory-generation mode: eqs. (4)-(26) and the properties Sec. III-B derives."""

from __future__ import annotations

import math

import pytest
import torch

from vanet.generation import Generator, SolverConfig, Status, output, output_inverse
from vanet.networks import ExactNetwork
from vanet.planning import GoalPlanner
from vanet.virtual import VirtualPoint

THETA0 = torch.full((5,), 0.3, dtype=torch.float64)
GOAL = (-0.2, 0.6)


def energy(arm, points, traj, b: int, i: int, plan: int) -> float:
    """V (9) at row i of element b with the plan (targets, weights) of row ``plan``, from the arm."""
    theta = traj.theta[b, i]
    x = arm.points(theta[None], points)[0]
    e = traj.targets[b, plan] - x
    big_e = 0.5 * (traj.weights[b, plan] * e * e).sum(-1)
    d = traj.theta[b, 0] - theta
    return float((traj.lam[b, i] * big_e).sum() + 0.5 * d @ d)


def goal_run(arm, theta0=THETA0, goal=GOAL, **solver):
    points = [VirtualPoint(arm.n_joints)]
    planner = GoalPlanner(goal, weight=1.0, schedule="inverse-distance")
    gen = Generator.from_network(
        ExactNetwork(arm, points), [planner], arm.limits(), SolverConfig(**solver)
    )
    return points, gen.run(theta0)


def test_output_function_round_trip_and_limits(planar5):
    limits = torch.tensor([[-math.pi, math.pi], [-0.5, 1.0]], dtype=torch.float64)
    theta = torch.tensor([[0.3, 0.2], [-3.0, -0.49]], dtype=torch.float64)
    u = output_inverse(theta, limits)
    # Round trip of asin/sin in float64: a few ulps of the joint range.
    assert torch.allclose(output(u, limits), theta, atol=1e-14)
    wild = torch.linspace(-50, 50, 1001, dtype=torch.float64)[:, None].expand(-1, 2)
    th = output(wild, limits)
    assert (th >= limits[:, 0]).all() and (th <= limits[:, 1]).all()  # (25) for any u


@pytest.mark.parametrize("integrator", ["implicit-euler", "heun", "rkf45", "euler"])
def test_end_effector_reaches_goal_with_v_monotone_and_limits(planar5, integrator):
    points, traj = goal_run(planar5, integrator=integrator)
    assert traj.status == (Status.CONVERGED,)
    assert float(traj.error[0, 0]) < 1e-4  # the solver's tol (0.1 mm)
    limits = planar5.limits()
    assert (traj.theta >= limits[:, 0]).all() and (traj.theta <= limits[:, 1]).all()
    for i in range(int(traj.steps[0])):
        # Each accepted step lowers V at the step's fixed plan (W is updated between steps).
        assert energy(planar5, points, traj, 0, i + 1, i) <= energy(planar5, points, traj, 0, i, i)
