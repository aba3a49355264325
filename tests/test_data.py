"""Teaching data: the paper's 5^5 posture grid, random postures, held-out sets, bad data configs."""

from __future__ import annotations

import itertools
import math

import pytest
import torch
from conftest import CONFIGS

from vanet.app.config import load_config
from vanet.app.recipes.train_recipe import TrainConfig
from vanet.arms.virtual import VirtualPoint
from vanet.errors import ConfigError
from vanet.training.teaching_data import DataConfig, make_data, posture_grid, random_postures

PAPER_POINTS = [VirtualPoint.joint(j) for j in range(2, 6)] + [VirtualPoint(5)]


def test_grid_is_every_combination_in_product_order():
    values = (0.0, 0.5, 1.0, 1.5, 2.0)
    grid = posture_grid(values, 5)
    assert grid.shape == (3125, 5)  # 5^5, Sec. III-C.1
    assert grid.tolist() == [list(p) for p in itertools.product(values, repeat=5)]


def test_teaching_signals_are_the_exact_virtual_end_points(planar5):
    train, validation = make_data(DataConfig(), planar5, PAPER_POINTS)
    assert validation is None
    assert train.targets.shape == (3125, 5, 2)
    # Independent reference: eqs. (20)/(21) written out for every posture and point.
    phi = train.theta.cumsum(dim=-1)
    tips = (0.4 * torch.stack((phi.cos(), phi.sin()), dim=-1)).cumsum(dim=1)  # joints 2..5, end
    # 1e-15: the two sums differ only in rounding of five float64 terms below 2 m.
    torch.testing.assert_close(train.targets, tips, rtol=0, atol=1e-15)


def test_random_postures_lie_in_the_box_and_follow_the_seed(planar5):
    cfg = DataConfig(sampling="random", samples=500, validation=200, seed=3)
    train, validation = make_data(cfg, planar5, PAPER_POINTS)
    again, _ = make_data(cfg, planar5, PAPER_POINTS)
    assert torch.equal(train.theta, again.theta)
    for s in (train, validation):
        assert (s.theta.abs() <= math.pi).all()  # the joint limits of Table II's arm
    assert train.theta.shape == (500, 5) and validation.theta.shape == (200, 5)
    other, _ = make_data(DataConfig(sampling="random", samples=500, seed=4), planar5, PAPER_POINTS)
    assert not torch.equal(train.theta, other.theta)


def test_validation_set_is_held_out_within_the_grid_span(planar5):
    train, validation = make_data(DataConfig(validation=300), planar5, PAPER_POINTS)
    assert ((validation.theta >= 0.0) & (validation.theta <= 2.0)).all()
    # Uniform draws never land on the grid values (a set of measure zero).
    on_grid = torch.isin(
        validation.theta, torch.tensor([0.0, 0.5, 1.0, 1.5, 2.0], dtype=torch.float64)
    )
    assert not on_grid.all(dim=-1).any()
    torch.testing.assert_close(validation.targets, planar5.points(validation.theta, PAPER_POINTS))


def test_random_range_restricts_the_box(gen):
    box = DataConfig(sampling="random", range=(-0.5, 0.25)).domain(torch.zeros(3, 2))
    theta = random_postures(box, 1000, gen)
    assert ((theta >= -0.5) & (theta <= 0.25)).all()


@pytest.mark.parametrize(
    ("override", "message"),
    [
        ("data.grid=[0, 0.5, 0.5]", "data.grid: values must be distinct"),
        ("data.grid=[0, 4.0]", "data.grid: 4 rad is outside joint 1's limits"),
        ("data.range=[1, -1]", "data.range: low must be < high"),
        ("data.validation=-1", "data.validation: must be in [0, 1e+07], got -1"),
        ("data.samples=0", "data.samples: must be in [1, 1e+07], got 0"),
        ("data.samples=1000000000", "data.samples: must be in [1, 1e+07], got 1000000000"),
    ],
)
def test_bad_data_configs_are_one_line(override, message):
    path = CONFIGS / "train.yaml"
    with pytest.raises(ConfigError) as info:
        load_config(path, TrainConfig, [override])
    text = str(info.value)
    assert "\n" not in text and text.startswith(f"{path}: {message}")
