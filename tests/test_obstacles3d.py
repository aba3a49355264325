"""3-D obstacles: exact signed distances of link segments against dense sampling, link radii, the
3-D repulsion of the potential-field planner, and the iiwa14's links among them."""

from __future__ import annotations

import dataclasses
import math

import pytest
import torch

from vanet.app.config import parse_config
from vanet.arms.chain import ChainArm
from vanet.errors import ConfigError
from vanet.planning.field import CircleBatch, FieldConfig, Sensor, repulsion
from vanet.planning.field_planner import PotentialFieldPlanner
from vanet.planning.obstacles import (
    Box,
    Box3D,
    Capsule3D,
    Obstacle3D,
    Sphere,
    _segment_segment,
    _segments_distance,
    clearance,
    link_distances,
)

F64 = torch.float64
OBSTACLES = [
    Sphere((0.3, 0.4, -0.1), 0.25),
    Capsule3D((-0.2, 0.1, 0.3), (0.4, -0.3, -0.2), 0.1),
    Box3D((0.1, -0.2, 0.2), (0.3, 0.15, 0.2), rpy=(0.4, -0.7, 1.1)),
]
SAMPLES = 10001


def sampled_segment_distance(obstacle, a, b):
    t = torch.linspace(0, 1, SAMPLES, dtype=F64)
    pts = a[..., None, :] + t[:, None] * (b - a)[..., None, :]
    return obstacle.point_distance(pts).amin(-1)


@pytest.mark.parametrize("obstacle", OBSTACLES, ids=lambda o: o.type)
def test_segment_distance_equals_dense_sampling(obstacle, gen):
    a = torch.rand(150, 3, generator=gen, dtype=F64) * 1.6 - 0.8
    b = torch.rand(150, 3, generator=gen, dtype=F64) * 1.6 - 0.8
    exact = obstacle.segment_distance(a, b)
    sampled = sampled_segment_distance(obstacle, a, b)
    # the SDF is 1-Lipschitz, so the sampled minimum overshoots by at most half a sample spacing;
    # the exact value is a true minimum, so sampling never finds less (rounding 1e-12)
    spacing = (b - a).norm(dim=-1) / (SAMPLES - 1)
    assert (sampled - exact >= -1e-12).all()
    assert (sampled - exact <= spacing / 2 + 1e-12).all()
    assert (exact < 0).any() and (exact > 0).any()  # the draw covers hits and misses


def test_segment_segment_distance_in_the_plane_equals_the_2d_one(gen):
    """The closest-point algorithm of the 3-D capsules against the planar crossing test."""
    p = torch.rand(4, 500, 2, generator=gen, dtype=F64) * 2 - 1
    flat = _segment_segment(p[0], p[1], p[2], p[3])
    lift = torch.cat((p, torch.zeros(4, 500, 1, dtype=F64)), -1)
    torch.testing.assert_close(_segments_distance(*lift), flat, rtol=0, atol=1e-12)  # rounding


def test_segment_segment_distance_special_cases():
    def seg(*xyz):
        return torch.tensor(xyz, dtype=F64)

    a, b = seg(0, 0, 0), seg(1, 0, 0)
    cases = [
        (seg(0.5, 1, 0), seg(0.5, 1, 1), 1.0),  # perpendicular, skew
        (seg(2, 0.3, 0), seg(3, 0.3, 0), math.hypot(1, 0.3)),  # parallel, beyond the end
        (seg(0.2, 0, 0.4), seg(0.7, 0, 0.4), 0.4),  # parallel, overlapping
        (seg(0.5, -1, 0), seg(0.5, 1, 0), 0.0),  # crossing
        (seg(0.3, 0.2, 0.1), seg(0.3, 0.2, 0.1), math.hypot(0.2, 0.1)),  # a point
    ]
    for c, d, expected in cases:
        assert float(_segments_distance(a, b, c, d)) == pytest.approx(expected, abs=1e-15)
    assert float(_segments_distance(a, a, a, a)) == 0.0  # two points


def test_box3d_distance_equals_the_planar_box_through_its_middle(gen):
    """A box turned about z, seen in its mid-plane, is the planar box of the same angle."""
    box = Box3D((0.1, -0.2, 0.5), (0.3, 0.15, 0.2), rpy=(0.0, 0.0, 0.8))
    flat = Box((0.1, -0.2), (0.3, 0.15), angle=0.8)
    xy = torch.rand(400, 2, generator=gen, dtype=F64) * 1.6 - 0.7
    z = 0.5 + (torch.rand(400, 1, generator=gen, dtype=F64) * 2 - 1) * 0.05  # within 5 cm of mid
    d3, d2 = box.point_distance(torch.cat((xy, z), -1)), flat.point_distance(xy)
    outside = d2 > 0  # outside in the plane, inside in z: the same distance
    torch.testing.assert_close(d3[outside], d2[outside], rtol=0, atol=1e-14)
    inside = d2 < 0  # inside: the nearest face is a side face unless z's face is nearer
    expected = torch.maximum(d2[inside], (z[inside, 0] - 0.5).abs() - 0.2)
    torch.testing.assert_close(d3[inside], expected, rtol=0, atol=1e-14)


def test_link_radii_turn_segments_into_capsules():
    joints = torch.tensor([[[0.0, 0.0, 0.0], [0.0, 0.0, 0.4], [0.4, 0.0, 0.4]]], dtype=F64)
    ball = Sphere((0.2, 0.3, 0.4), 0.1)
    d = link_distances(joints, [ball])
    torch.testing.assert_close(
        d[0, :, 0], torch.tensor([math.hypot(0.2, 0.3) - 0.1, 0.2], dtype=F64)
    )
    thick = link_distances(joints, [ball], radii=torch.tensor([0.05, 0.02], dtype=F64))
    torch.testing.assert_close(thick, d - torch.tensor([0.05, 0.02], dtype=F64)[:, None])
    assert clearance(joints, [ball], radii=0.05).item() == pytest.approx(0.15, abs=1e-15)
    with pytest.raises(ValueError, match="radii: expected 1 or 2 values"):
        link_distances(joints, [ball], radii=torch.zeros(3, dtype=F64))
    with pytest.raises(ValueError, match="radii: must be finite and >= 0"):
        clearance(joints, [ball], radii=-0.1)


def test_iiwa_links_against_dense_sampling(gen):
    """The iiwa's links (joint 1 .. flange, 7 segments) among the three shapes, in metres."""
    arm = ChainArm.from_urdf("iiwa14.urdf", planar=False)
    theta = (torch.rand(8, 7, generator=gen, dtype=F64) * 2 - 1) * arm.limits()[:, 1]
    joints = arm.joint_positions(theta)  # (8, 8, 3)
    scene = [
        Sphere((0.4, 0.2, 0.8), 0.15),
        Capsule3D((0.5, -0.5, 0.0), (0.5, 0.5, 0.6), 0.05),
        Box3D((-0.4, 0.0, 0.5), (0.1, 0.3, 0.2), rpy=(0.0, 0.3, 0.0)),
    ]
    exact = link_distances(joints, scene)  # (8, 7, 3)
    a, b = joints[:, :-1], joints[:, 1:]
    sampled = torch.stack([sampled_segment_distance(o, a, b) for o in scene], -1)
    spacing = (b - a).norm(dim=-1)[..., None] / (SAMPLES - 1)
    assert ((sampled - exact) >= -1e-12).all() and ((sampled - exact) <= spacing / 2 + 1e-12).all()
    assert (exact < 0).any()  # some postures collide


def test_potential_field_repulsion_in_3d():
    """R = k (ρ0/d − 1)_+ n with n the outward normal, sensed in space by the same planner."""
    field = FieldConfig(influence=0.2, gain=2.0, step=0.05)
    ball = Sphere((0.0, 0.0, 1.0), 0.1)
    box = Box3D((1.0, 0.0, 0.0), (0.1, 0.1, 0.1))
    x = torch.tensor([[0.0, 0.12, 1.0], [0.0, 0.0, 1.3], [1.0, 0.0, 0.15]], dtype=F64)
    d, n = Sensor([ball, box])(x)
    torch.testing.assert_close(
        d[:, 0], torch.tensor([0.02, 0.2, math.hypot(1, 0.85) - 0.1], dtype=F64)
    )
    torch.testing.assert_close(n[0, 0], torch.tensor([0.0, 1.0, 0.0], dtype=F64))  # radial
    torch.testing.assert_close(n[2, 1], torch.tensor([0.0, 0.0, 1.0], dtype=F64))  # the top face
    r = repulsion(x, Sensor([ball, box]), field)
    expected = torch.tensor(
        [[0.0, 2.0 * (0.2 / 0.02 - 1), 0.0], [0.0] * 3, [0.0, 0.0, 2.0 * (0.2 / 0.05 - 1)]],
        dtype=F64,
    )
    torch.testing.assert_close(r, expected, rtol=1e-12, atol=1e-12)
    # a virtual end-point's plan steps away along R, at most the step length L
    plan = PotentialFieldPlanner([ball, box], field=field).plan(x, torch.zeros(3, dtype=F64))
    assert ((plan.target - x).norm(dim=-1) <= field.step + 1e-15).all()
    assert (((plan.target - x) * r).sum(-1) >= 0).all()


def test_a_batch_of_balls_senses_and_measures_as_one_sphere_per_element(gen):
    """CircleBatch in 3-D (benchmarks/scenes3d.py): element b's distances are Sphere b's."""
    centers = torch.rand(4, 3, generator=gen, dtype=F64)
    radii = 0.05 + 0.1 * torch.rand(4, generator=gen, dtype=F64)
    batch = CircleBatch(centers, radii)
    x = torch.rand(4, 3, generator=gen, dtype=F64) * 2 - 0.5
    a, b = (torch.rand(4, 5, 3, generator=gen, dtype=F64) * 2 - 0.5 for _ in range(2))
    d, n = Sensor([batch])(x)
    for k in range(4):
        ball = Sphere(tuple(centers[k].tolist()), float(radii[k]))
        bd, bn = Sensor([ball])(x[k : k + 1])
        torch.testing.assert_close(d[k], bd[0], rtol=0, atol=1e-14)  # float64 round-off
        torch.testing.assert_close(n[k], bn[0], rtol=0, atol=1e-14)
        torch.testing.assert_close(
            batch.segment_distance(a, b)[k], ball.segment_distance(a[k], b[k]), rtol=0, atol=1e-14
        )


@dataclasses.dataclass(frozen=True)
class Scene:
    obstacles: tuple[Obstacle3D, ...] = ()


def test_3d_obstacles_from_config_by_type():
    cfg = parse_config(
        {
            "obstacles": [
                {"type": "sphere", "center": [0.3, 0.4, 0.5], "radius": 0.1},
                {"type": "capsule3d", "a": [0, 0, 0], "b": [0, 0, 1], "radius": 0.02},
                {
                    "type": "box3d",
                    "center": [0.5, 0, 0.3],
                    "half_extents": [0.2, 0.3, 0.01],
                    "rpy": ["pi/2", 0, 0],
                },
            ]
        },
        Scene,
    )
    assert cfg.obstacles == (
        Sphere((0.3, 0.4, 0.5), 0.1),
        Capsule3D((0.0, 0.0, 0.0), (0.0, 0.0, 1.0), 0.02),
        Box3D((0.5, 0.0, 0.3), (0.2, 0.3, 0.01), (math.pi / 2, 0.0, 0.0)),
    )
    with pytest.raises(ConfigError, match=r"obstacles\[0\]\.radius: must be > 0"):
        parse_config({"obstacles": [{"type": "sphere", "center": [0, 0, 0], "radius": 0}]}, Scene)
    with pytest.raises(ConfigError, match=r"obstacles\[0\]\.half_extents: must be > 0"):
        parse_config(
            {"obstacles": [{"type": "box3d", "center": [0, 0, 0], "half_extents": [1, 0, 1]}]},
            Scene,
        )


def test_a_motion_stopped_by_the_step_limit_is_not_called_a_trap():
    """assess with the solver's status: max_steps short of the goal is its own outcome."""
    from vanet.generation import Status
    from vanet.planning.field import Outcome, assess

    # a straight two-link arm along x, 1 m from a ball, its tip 0.5 m from the goal
    joints = torch.tensor([[[[0.0, 0, 0], [0.5, 0, 0], [1.0, 0, 0]]] * 2], dtype=torch.float64)
    ball = [Sphere((0.0, 1.0, 0.0), 0.1)]
    s, goal = torch.tensor([[0.0, 1.0]]), [1.5, 0.0, 0.0]
    outcome = {
        st: assess(joints, s, ball, goal, status=(st,)).outcome[0]
        for st in (Status.MAX_STEPS, Status.STATIONARY, Status.LOCAL_MINIMUM)
    }
    assert outcome[Status.MAX_STEPS] is Outcome.MAX_STEPS
    assert outcome[Status.STATIONARY] is outcome[Status.LOCAL_MINIMUM] is Outcome.TRAPPED
    assert assess(joints, s, ball, goal).outcome[0] is Outcome.TRAPPED  # no status: as before
    # a reached goal stays reached whatever the status
    near = assess(joints, s, ball, [1.0, 0.0, 0.0], status=(Status.MAX_STEPS,))
    assert near.outcome[0] is Outcome.REACHED
