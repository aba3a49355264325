"""Exact signed distances from link segments to obstacles, against dense sampling."""

from __future__ import annotations

import dataclasses

import pytest
import torch

from vanet.app.config import parse_config
from vanet.errors import ConfigError
from vanet.planning.obstacles import Box, Capsule, Circle, Obstacle, clearance, link_distances

OBSTACLES = [
    Circle((0.3, 0.4), 0.15),
    Capsule((-0.2, 0.1), (0.4, -0.3), 0.05),
    Box((0.1, -0.2), (0.2, 0.1), angle=0.6),
]


def sampled_segment_distance(obstacle, a, b, samples=20001):
    t = torch.linspace(0, 1, samples, dtype=torch.float64)
    pts = a[..., None, :] + t[:, None] * (b - a)[..., None, :]
    return obstacle.point_distance(pts).amin(-1)


@pytest.mark.parametrize("obstacle", OBSTACLES, ids=lambda o: o.type)
def test_segment_distance_equals_dense_sampling(obstacle, gen):
    a = torch.rand(200, 2, generator=gen, dtype=torch.float64) * 1.6 - 0.8
    b = torch.rand(200, 2, generator=gen, dtype=torch.float64) * 1.6 - 0.8
    exact = obstacle.segment_distance(a, b)
    sampled = sampled_segment_distance(obstacle, a, b)
    # the SDF is 1-Lipschitz, so the sampled minimum overshoots by at most half a sample spacing
    spacing = (b - a).norm(dim=-1) / 20000
    assert (sampled - exact >= -1e-12).all()
    assert (sampled - exact <= spacing / 2 + 1e-12).all()
    assert (exact < 0).any() and (exact > 0).any()  # the draw covers hits and misses


def test_circle_closed_forms():
    c = Circle((0.0, 1.0), 0.25)
    seg = torch.tensor([[-1.0, 0.0], [1.0, 0.0]], dtype=torch.float64)
    assert c.segment_distance(seg[0], seg[1]).item() == pytest.approx(0.75, abs=1e-15)
    through = torch.tensor([[0.0, 0.5], [0.0, 1.5]], dtype=torch.float64)
    assert c.segment_distance(through[0], through[1]).item() == pytest.approx(-0.25, abs=1e-15)
    end = torch.tensor([[2.0, 1.0], [3.0, 1.0]], dtype=torch.float64)  # nearest at the endpoint
    assert c.segment_distance(end[0], end[1]).item() == pytest.approx(1.75, abs=1e-15)


def test_link_distances_and_clearance_of_an_arm():
    joints = torch.tensor([[[0.0, 0.0], [0.4, 0.0], [0.4, 0.4]]], dtype=torch.float64)  # (1, 3, 2)
    obstacles = [Circle((0.2, 0.3), 0.1), Circle((1.0, 1.0), 0.1)]
    d = link_distances(joints, obstacles)
    assert d.shape == (1, 2, 2)
    torch.testing.assert_close(d[0, :, 0], torch.tensor([0.2, 0.1], dtype=torch.float64))
    assert clearance(joints, obstacles).item() == pytest.approx(0.1, abs=1e-15)
    assert clearance(joints, []).item() == float("inf")


@dataclasses.dataclass(frozen=True)
class Scene:
    obstacles: tuple[Obstacle, ...] = ()


def test_obstacles_from_config_by_type():
    cfg = parse_config(
        {
            "obstacles": [
                {"type": "circle", "center": [0.3, 0.4], "radius": 0.15},
                {"type": "box", "center": [0, 0], "half_extents": [0.1, 0.2]},
            ]
        },
        Scene,
    )
    assert cfg.obstacles == (Circle((0.3, 0.4), 0.15), Box((0.0, 0.0), (0.1, 0.2)))
    with pytest.raises(ConfigError, match=r"obstacles\[0\]\.type: must be one of 'circle'"):
        parse_config({"obstacles": [{"type": "cone"}]}, Scene)
    with pytest.raises(ConfigError, match=r"obstacles\[0\]\.radius: must be > 0"):
        parse_config({"obstacles": [{"type": "circle", "center": [0, 0], "radius": 0}]}, Scene)
