"""The ring-layout feasibility check, on maps whose answer is worked out by hand."""

from __future__ import annotations

import math

import numpy as np
import pytest

from envs.scenario import RobotStart, Scenario, Wall
from envs.sensing import NoiseModel
from train.feasibility import FeasibilityConfig, ring_layout_feasibility, scenario_feasibility

NOISE = NoiseModel()
RADIUS = 0.25


def _capsules(*walls: Wall) -> np.ndarray:
    return Scenario(robots=(RobotStart(x=-3.0, y=-2.5),), obstacles=walls).static_capsules()


def _check(robot_xy, capsules, **config):
    return ring_layout_feasibility(
        np.asarray(robot_xy, dtype=np.float64),
        np.zeros(2),
        capsules,
        robot_radius_m=RADIUS,
        desired_distance_m=1.0,
        noise=NOISE,
        config=FeasibilityConfig(**config),
    )


def test_an_open_field_has_a_perfect_layout_for_two_robots():
    result = _check([[-3.0, -2.0], [3.0, 2.0]], _capsules())
    assert result.feasible and result.reason is None
    assert result.best_efficiency == pytest.approx(1.0)
    assert result.usable.all()
    bearings = np.arctan2(result.layout_xy[:, 1], result.layout_xy[:, 0])
    gap = np.degrees(np.mod(bearings[1] - bearings[0], np.pi))
    assert gap == pytest.approx(90.0)


def test_a_corridor_leaves_only_parallel_lines_of_sight():
    # Walls 0.6 m above and below the ball: a robot's surface 0.2 m clear of them has its
    # centre within 0.1 m of the axis, so on the ring only bearings within asin(0.1) of 0 or
    # 180 degrees are usable: at 5-degree steps, 0 and +-5 on each side. The best layout takes
    # 5 and 175 degrees (doubled: +-10), and with p, q the information along and across a line
    # of sight at 1 m the efficiency is 1 - ((p - q) / (p + q))^2 cos^2(10 deg).
    corridor = _capsules(Wall(a=(-3.5, 0.6), b=(3.5, 0.6)), Wall(a=(-3.5, -0.6), b=(3.5, -0.6)))
    result = _check([[-2.5, 0.0], [2.5, 0.0]], corridor)
    radial, tangential = 0.02 + 0.04, 0.01 + 0.02
    p, q = 1 / radial**2, 1 / tangential**2
    expected = 1 - ((p - q) / (p + q)) ** 2 * math.cos(math.radians(10.0)) ** 2
    assert not result.feasible
    assert "efficiency" in result.reason
    assert result.best_efficiency == pytest.approx(expected, rel=1e-9)
    assert sorted(np.flatnonzero(result.usable[0]).tolist()) == [0, 1, 35, 36, 37, 71]


def test_a_closed_box_round_the_ball_is_unreachable():
    box = _capsules(
        Wall(a=(-1.6, -1.6), b=(1.6, -1.6)),
        Wall(a=(1.6, -1.6), b=(1.6, 1.6)),
        Wall(a=(1.6, 1.6), b=(-1.6, 1.6)),
        Wall(a=(-1.6, 1.6), b=(-1.6, -1.6)),
    )
    result = _check([[-3.0, -2.5], [3.0, 2.5]], box)
    assert not result.feasible and result.layout_xy is None
    assert "reach no" in result.reason
    assert not result.usable.any()
    inside = _check([[0.0, -0.5], [0.0, 0.5]], box)
    assert inside.feasible


def test_a_start_closer_to_a_wall_than_the_free_nodes_still_leaves_it():
    # 0.05 m from the bottom boundary's surface: below the planner's free clearance (0.112 m),
    # so the start's own node is blocked, but the robot drives off the wall in a straight line.
    result = _check([[-2.0, -3.0 + 0.05 + RADIUS + 0.05], [2.0, 2.0]], _capsules())
    assert result.feasible and result.usable.all()


def test_mates_kept_apart_rule_out_a_crowded_ring():
    # Three robots need three positions 2 * radius + clearance apart: on a ring of 1 m at most
    # floor(2 pi / (2 asin(0.75 / 2))) = 8 fit, so eight clear positions take 3 robots, but a
    # clearance of 1.5 m (chord 2 m, the diameter) leaves no three positions apart.
    free = _capsules()
    starts = [[-3.0, -2.0], [3.0, 2.0], [3.0, -2.0]]
    assert _check(starts, free, ring_points=24).feasible
    crowded = _check(starts, free, ring_points=24, mate_clearance_m=1.5)
    assert not crowded.feasible and "apart" in crowded.reason


def test_scenario_feasibility_reads_the_drawn_map():
    result = scenario_feasibility("paper_wall", seed=0)
    assert result.feasible and result.layout_xy.shape == (2, 2)


@pytest.mark.parametrize(
    ("field", "value"),
    [
        ("ring_points", 0),
        ("ring_points", 2.5),
        ("obstacle_margin_m", -0.1),
        ("mate_clearance_m", math.nan),
        ("min_efficiency", 1.5),
        ("max_layouts", 0),
    ],
)
def test_bad_config_names_the_field(field, value):
    with pytest.raises(ValueError, match=f"FeasibilityConfig.{field}"):
        FeasibilityConfig(**{field: value})


def test_too_many_layouts_is_refused_by_name():
    with pytest.raises(ValueError, match="max_layouts"):
        _check([[-3.0, -2.0], [3.0, 2.0], [3.0, -2.0]], _capsules(), max_layouts=10)
