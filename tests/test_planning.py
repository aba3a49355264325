"""End-point trajectory planning among obstacles (Sec. III-A, III-C.2, Fig. 10)."""

from __future__ import annotations

import pytest
import torch
from conftest import CONFIGS

from vanet.app.config import load_config
from vanet.app.recipes.generate_recipe import GenerateConfig, build, judge
from vanet.arms.virtual import VirtualPoint
from vanet.generation import Generator, SolverConfig
from vanet.networks import ExactNetwork
from vanet.planning.field import CircleBatch, FieldConfig, Outcome, Sensor, assess, repulsion
from vanet.planning.field_planner import PotentialFieldPlanner
from vanet.planning.fixed_targets import GoalPlanner
from vanet.planning.obstacles import Box, Capsule, Circle
from vanet.planning.planners import build_planner

SHAPES = [
    Circle((0.3, 0.4), 0.15),
    Capsule((-0.2, 0.1), (0.4, -0.3), 0.05),
    Box((0.1, -0.2), (0.2, 0.1), angle=0.6),
]
FIELD = FieldConfig(influence=0.15, gain=3.0, step=0.05)


def central_difference_normal(obstacle, x, h=1e-6):
    """∂d/∂X by central differences, (B, 2)."""
    cols = []
    for i in range(2):
        dx = torch.zeros_like(x)
        dx[:, i] = h
        cols.append((obstacle.point_distance(x + dx) - obstacle.point_distance(x - dx)) / (2 * h))
    return torch.stack(cols, -1)


def test_sensor_distances_and_normals_against_central_differences(gen):
    x = torch.rand(300, 2, generator=gen, dtype=torch.float64) * 1.6 - 0.8
    d, n = Sensor(SHAPES)(x)
    assert d.shape == (300, 3) and n.shape == (300, 3, 2)
    for j, shape in enumerate(SHAPES):
        torch.testing.assert_close(d[:, j], shape.point_distance(x), rtol=0, atol=1e-15)
        fd = central_difference_normal(shape, x)
        # central differences of a piecewise-smooth SDF: O(h^2) = 1e-12 away from its creases; the
        # box SDF has creases on the diagonals inside and along the corner normals, where the
        # one-sided slopes differ: keep the points more than 10 h from where fd and autograd part
        smooth = (fd - n[:, j]).norm(dim=-1) < 1e-3
        assert smooth.float().mean() > 0.95  # only a few points lie on creases
        torch.testing.assert_close(n[smooth, j], fd[smooth], rtol=0, atol=1e-7)
        # unit normals wherever the SDF is differentiable (|∇d| = 1, the eikonal property)
        torch.testing.assert_close(
            n[smooth, j].norm(dim=-1), torch.ones(int(smooth.sum()), dtype=x.dtype)
        )


def test_repulsion_is_the_firas_shape_of_a_circle():
    c = Circle((0.0, 1.0), 0.2)
    d = torch.tensor([0.01, 0.05, 0.1, 0.149, 0.151, 0.3], dtype=torch.float64)
    x = torch.stack((torch.zeros_like(d), 1.0 - 0.2 - d), -1)  # straight below the centre
    r = repulsion(x, Sensor([c]), FIELD)
    expected = FIELD.gain * (FIELD.influence / d - 1).clamp_min(0)
    torch.testing.assert_close(r[:, 0], torch.zeros_like(d), rtol=0, atol=1e-15)
    torch.testing.assert_close(-r[:, 1], expected, rtol=1e-12, atol=1e-15)  # pointing away: -y
    assert (r[-2:] == 0).all()  # not felt beyond the influence distance


def test_virtual_point_steps_away_from_obstacles_with_priority_near_them():
    c = Circle((0.0, 0.0), 0.1)
    planner = PotentialFieldPlanner([c], field=FIELD, weight=0.5)
    d = torch.tensor([0.005, 0.03, 0.1, 0.2], dtype=torch.float64)
    x = torch.stack((0.1 + d, torch.zeros_like(d)), -1)
    plan = planner.plan(x, torch.zeros(4, dtype=x.dtype))
    e = plan.target - x
    r = FIELD.gain * (FIELD.influence / d - 1).clamp_min(0)
    # the force W e the subsystem exerts is w R, in the direction opposing the obstacle (+x)
    torch.testing.assert_close((plan.weight * e)[:, 0], 0.5 * r, rtol=1e-12, atol=1e-15)
    torch.testing.assert_close(e[:, 1], torch.zeros(4, dtype=x.dtype))
    assert (e.norm(dim=-1) <= FIELD.step * (1 + 1e-12)).all()  # a step of at most L
    assert (plan.weight[:, 0].diff() <= 0).all()  # priority grows as the point nears the obstacle
    assert e[-1].abs().max() == 0  # beyond ρ0: no target of its own (X* = X, E = 0)


def test_end_effector_far_from_obstacles_is_the_goal_planner(gen):
    goal = (0.4, -0.3)
    x = torch.rand(50, 2, generator=gen, dtype=torch.float64)
    far = Circle((5.0, 5.0), 0.1)
    field = PotentialFieldPlanner([far], goal, FIELD).plan(x, torch.zeros(50, dtype=x.dtype))
    plain = GoalPlanner(goal, schedule="inverse-distance").plan(x, torch.zeros(50, dtype=x.dtype))
    torch.testing.assert_close(field.target, plain.target, rtol=0, atol=0)
    torch.testing.assert_close(field.weight, plain.weight, rtol=0, atol=0)


def test_end_effector_composes_goal_and_repulsion_and_keeps_a_goal_near_an_obstacle():
    c = Circle((0.0, 0.0), 0.1)
    goal = torch.tensor([0.0, 0.16], dtype=torch.float64)  # 6 cm from the obstacle, within ρ0
    planner = PotentialFieldPlanner([c], goal, FIELD)
    s = torch.zeros(1, dtype=torch.float64)
    at_goal = planner.plan(goal[None], s)
    torch.testing.assert_close(at_goal.target, goal[None], rtol=0, atol=1e-15)  # an equilibrium
    x = torch.tensor([[0.11, -0.05]], dtype=torch.float64)  # 0.24 m from G, 2 cm from the circle
    plan = planner.plan(x, s)
    to = goal - x[0]
    rho = to.norm()
    d = x[0].norm() - 0.1
    r = FIELD.gain * (FIELD.influence / d - 1) * x[0] / x[0].norm()
    force = plan.weight[0] * (plan.target[0] - x[0])
    torch.testing.assert_close(force, to / rho + r, rtol=1e-12, atol=1e-15)


@pytest.mark.parametrize("side", [1.0, -1.0])
def test_circulation_turns_the_end_effector_round_an_obstacle_on_the_base_side(side):
    # The end-effector at (1.2, 0.5 side) heads left for G; a circle of radius 0.1 lies 0.15 m in
    # front of it (within ρ0 = 0.2). Its normal is +x, the base (origin) lies toward -side in y:
    # the tangential term is C = c k (ρ0/d - 1) (0, -side), beside the paper's repulsion.
    x = torch.tensor([[1.2, 0.5 * side]], dtype=torch.float64)
    goal = torch.tensor([-0.2, 0.5 * side], dtype=torch.float64)
    obstacle = Circle((0.95, 0.5 * side), 0.1)
    s = torch.zeros(1, dtype=torch.float64)
    paper = FieldConfig(influence=0.2, gain=3.0, step=0.05)
    turned = FieldConfig(influence=0.2, gain=3.0, step=0.05, circulation=2.0)
    plain = PotentialFieldPlanner([obstacle], goal, paper).plan(x, s)
    plan = PotentialFieldPlanner([obstacle], goal, turned).plan(x, s)
    torch.testing.assert_close(plan.weight, plain.weight, rtol=0, atol=0)
    force = plan.weight[0] * (plan.target[0] - x[0])
    force0 = plain.weight[0] * (plain.target[0] - x[0])
    expected = 2.0 * 3.0 * (0.2 / 0.15 - 1.0) * torch.tensor([0.0, -side], dtype=torch.float64)
    # O(1) forces recovered from targets and weights: a few roundings (the x-component is 0 up
    # to 1e-15)
    torch.testing.assert_close(force - force0, expected, rtol=1e-12, atol=1e-15)
    # An obstacle behind (the goal on the other side) or beyond ρ0 adds nothing.
    for other, g in ((obstacle, torch.tensor([2.5, 0.5 * side])), (Circle((0.8, 0.5), 0.1), goal)):
        g = g.to(torch.float64)
        a = PotentialFieldPlanner([other], g, turned).plan(x, s)
        b = PotentialFieldPlanner([other], g, paper).plan(x, s)
        torch.testing.assert_close(a.target, b.target, rtol=0, atol=0)


def test_the_circulation_beyond_the_paper_is_off_by_default():
    assert FieldConfig().circulation == 0.0


def test_circle_batch_equals_one_circle_per_scene(gen):
    centers = torch.rand(4, 2, generator=gen, dtype=torch.float64)
    radii = 0.1 + 0.1 * torch.rand(4, generator=gen, dtype=torch.float64)
    batch = CircleBatch(centers, radii)
    x = torch.rand(4, 7, 2, generator=gen, dtype=torch.float64)
    y = torch.rand(4, 7, 2, generator=gen, dtype=torch.float64)
    for b in range(4):
        one = Circle(tuple(centers[b].tolist()), float(radii[b]))
        torch.testing.assert_close(batch.point_distance(x)[b], one.point_distance(x[b]))
        torch.testing.assert_close(
            batch.segment_distance(x, y)[b], one.segment_distance(x[b], y[b])
        )


# ----------------------------------------------------------------------------------------------
# Fig. 10 through the configs and the generate command's builder


def fig10(name: str, *overrides: str):
    """Run a Fig. 10 config: (config, trajectory, (B, T, m + 1, 2) joints, assessment)."""
    cfg = load_config(CONFIGS / f"{name}.yaml", GenerateConfig, overrides)
    gen, theta0 = build(cfg)
    traj = gen.run(theta0)
    arm = cfg.arm.build()
    b, t, m = traj.theta.shape
    joints = arm.joint_positions(traj.theta.reshape(b * t, m)).reshape(b, t, m + 1, 2)
    return cfg, traj, joints, judge(cfg, traj)


@pytest.mark.slow
@pytest.mark.parametrize(("name", "fixed"), [("fig10a", ()), ("fig10b", (0,)), ("fig10c", (0, 1))])
def test_fig10_reaches_the_goal_without_collision_and_fixed_joints_never_move(name, fixed):
    cfg, traj, joints, verdict = fig10(name)
    goal = torch.tensor(cfg.generation.planners[-1].goal, dtype=torch.float64)
    assert verdict.outcome == (Outcome.REACHED,)
    assert (joints[0, -1, -1] - goal).norm() < 1e-3  # the 1 mm
    # exact segment distances at every accepted step, recomputed here independently of assess()
    dist = torch.stack(
        [o.segment_distance(joints[0, :, :-1], joints[0, :, 1:]) for o in cfg.generation.obstacles],
        -1,
    )
    assert (dist > 0).all()
    torch.testing.assert_close(verdict.clearance[0], dist.flatten(-2).amin(-1))
    for j in fixed:
        assert (traj.theta[0, :, j] == traj.theta[0, 0, j]).all()  # (26): exactly clamped


@pytest.mark.parametrize("name", ["fig10a", "fig10c"])
def test_without_the_obstacle_terms_the_same_scene_collides(name):
    *_, verdict = fig10(name, "generation.field.gain=0")
    assert verdict.outcome == (Outcome.COLLISION,)
    assert float(verdict.min_clearance[0]) < -0.05  # cut well into an obstacle, not grazing it


def test_a_goal_inside_an_obstacle_is_reported_not_missed_silently():
    *_, verdict = fig10("fig10a", "generation.goals=[[0.2, 0.47]]")
    assert verdict.outcome == (Outcome.GOAL_IN_OBSTACLE,)
    assert "inside obstacle 2" in verdict.message[0]
    assert torch.isfinite(verdict.clearance).all()


def test_a_goal_out_of_reach_of_the_working_joints_is_reported_as_unreachable():
    # joints 1 and 2 fixed: joint 3 stays at (0.71, 0.34), 1.71 m from G, beyond links 3-5 (1.2 m)
    cfg, traj, joints, verdict = fig10("fig10c", "generation.goals=[[-1.0, 0.3]]")
    assert torch.isfinite(traj.theta).all()
    ee_only = load_config(
        CONFIGS / "fig8a.yaml",
        GenerateConfig,
        ["generation.fixed=[1, 2]", "generation.goals=[[-1.0, 0.3]]"],
    )
    gen, theta0 = build(ee_only)
    reference = gen.run(theta0).error[:, -1]
    verdict = assess(joints, traj.s, cfg.generation.obstacles, (-1.0, 0.3), reference)
    assert verdict.outcome == (Outcome.UNREACHABLE,)
    assert "out of reach of the working joints" in verdict.message[0]


@pytest.mark.slow
def test_each_planner_uses_only_its_own_subsystems_information():
    """By construction: replaying each planner on its own recorded points alone gives the plans."""
    cfg, traj, _, _ = fig10("fig10a")
    arm = cfg.arm.build()
    for k, pc in enumerate(cfg.generation.planners):
        # a fresh planner that has never seen the other subsystems, fed only point k's rows
        alone = build_planner(pc, arm.task_dim, cfg.generation.obstacles, cfg.generation.field)
        plan = alone.plan(traj.points[0, :, k], traj.s[0])
        torch.testing.assert_close(plan.target, traj.targets[0, :, k], rtol=0, atol=0)
        torch.testing.assert_close(plan.weight, traj.weights[0, :, k], rtol=0, atol=0)


def test_batched_scenes_equal_looped(planar5):
    """Two scenes in one batch (CircleBatch, per-element goals) equal the scenes run one by one."""
    points = [VirtualPoint.joint(3), VirtualPoint(5)]
    centers = torch.tensor([[[0.12, 1.02]], [[0.75, 1.32]]], dtype=torch.float64)
    radii = torch.tensor([[0.14], [0.14]], dtype=torch.float64)
    goals = torch.tensor([[-0.2, 0.6], [0.3, 0.9]], dtype=torch.float64)
    theta0 = torch.full((2, 5), 0.3, dtype=torch.float64)
    solver = SolverConfig(max_steps=300)

    def generate(obs, goal, th):
        planners = [
            PotentialFieldPlanner(obs, None, FIELD),
            PotentialFieldPlanner(obs, goal, FIELD),
        ]
        net = ExactNetwork(planar5, points)
        return Generator.from_network(net, planners, planar5.limits(th), solver).run(th)

    batch = generate([CircleBatch(centers[:, 0], radii[:, 0])], goals, theta0)
    for b in range(2):
        one = generate(
            [Circle(tuple(centers[b, 0].tolist()), float(radii[b, 0]))], goals[b], theta0[b : b + 1]
        )
        mine = batch.element(b)
        assert mine.status == one.status
        # same arithmetic per element; batching only changes the reduction order: 1e-12
        torch.testing.assert_close(mine.theta, one.theta, rtol=0, atol=1e-12)


@pytest.mark.slow
def test_a_joint_that_fails_mid_motion_stops_there_and_the_rest_still_reach_the_goal():
    cfg, traj, joints, verdict = fig10("fig10_failure")
    s, theta3 = traj.s[0], traj.theta[0, :, 2]
    at = cfg.generation.failures["3"]
    assert (s == at).any()  # a step ends exactly where the joint fails
    assert (theta3[s >= at] == theta3[s == at][0]).all()  # clamped from then on (26)
    assert (theta3[s < at] - theta3[0]).abs().max() > 0.05  # it moved before it failed
    assert verdict.outcome == (Outcome.REACHED,)  # within 1 mm, clearance > 0 at every step
