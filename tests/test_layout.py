"""Seeded block layouts: deterministic, inside the block area, apart, clear of keep-outs."""

from __future__ import annotations

import math

import pytest

from bt_assembly.sim.layout import (
    LayoutConfig,
    _corners,
    rectangles_gap,
    sample_layout,
)

NAMES = ["black", "blue", "red", "green"]


def test_gap_of_rectangles():
    a = (0.0, 0.0, 0.075, 0.02, 0.0)
    assert math.isclose(rectangles_gap(a, (0.2, 0.0, 0.075, 0.02, 0.0)), 0.05)
    assert rectangles_gap(a, (0.05, 0.0, 0.075, 0.02, math.pi / 2)) < 0  # a cross
    assert rectangles_gap(a, (0.1, 0.0, 0.075, 0.02, math.pi / 2)) == pytest.approx(0.005)
    assert rectangles_gap(a, (0.0, 0.05, 0.075, 0.02, 0.0)) == pytest.approx(0.01)


def test_200_seeds_give_valid_layouts():
    config = LayoutConfig(keep_out=((0.45, 0.33, 0.15, 0.105, 0.0),))
    for seed in range(200):
        layout = sample_layout(NAMES, seed, config)
        rects = [p.rectangle(config.block_length_m, config.block_width_m) for p in layout]
        for i, rect in enumerate(rects):
            corners = _corners(rect)
            assert config.x_range_m[0] <= corners[:, 0].min() <= corners[:, 0].max() \
                <= config.x_range_m[1]
            assert config.y_range_m[0] <= corners[:, 1].min() <= corners[:, 1].max() \
                <= config.y_range_m[1]
            assert rectangles_gap(rect, config.keep_out[0]) >= config.clearance_m
            for other in rects[i + 1:]:
                assert rectangles_gap(rect, other) >= config.clearance_m, seed


def test_layouts_are_deterministic_and_vary_with_the_seed():
    assert sample_layout(NAMES, 7) == sample_layout(NAMES, 7)
    assert sample_layout(NAMES, 7) != sample_layout(NAMES, 8)


def test_impossible_config_fails_clearly():
    tight = LayoutConfig(x_range_m=(0.3, 0.35), y_range_m=(0.0, 0.05), max_attempts=3)
    with pytest.raises(RuntimeError, match="no layout of 4 blocks"):
        sample_layout(NAMES, 0, tight)
