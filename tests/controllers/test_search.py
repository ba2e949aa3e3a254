"""The search's goals: the last estimate first, then each robot's share of the lattice."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from controllers import NMPFC, NMPFCConfig
from controllers.search import SearchConfig, SearchMemory
from envs import EnvConfig, get_scenario, target_tracking_v3
from envs.plant import Plant

NO_CAPSULES = np.zeros((1, 1, 5))
NO_MASK = np.zeros((1, 1), dtype=bool)
FIELD = (8.0, 6.0)


def _goal(memory: SearchMemory, xy, known=False, target=(0.0, 0.0), mates=None):
    mates_xy = np.zeros((1, 1, 2)) if mates is None else np.asarray(mates, float)[None] - xy
    mate_mask = np.zeros((1, 1), bool) if mates is None else np.ones((1, len(mates)), bool)
    return memory.goals(
        np.asarray([xy], float),
        np.array([known]),
        np.asarray([target], float),
        mates_xy,
        mate_mask,
        NO_CAPSULES,
        NO_MASK,
    )[0]


def test_a_robot_goes_to_its_last_estimate_first() -> None:
    memory = SearchMemory(SearchConfig(), 1, robot_radius_m=0.25, field_size_m=FIELD)
    assert np.all(np.isnan(_goal(memory, (0.0, 0.0), known=True, target=(3.0, 1.0))))
    # The track is gone; the robot has moved: its goal is where it last had the target.
    np.testing.assert_allclose(_goal(memory, (-1.0, 0.0)), (4.0, 1.0))
    # Reached: from now on the lattice.
    goal = _goal(memory, (2.5, 1.0))
    assert not np.allclose(goal + (2.5, 1.0), (3.0, 1.0))


def test_robots_split_the_lattice_and_visit_every_waypoint() -> None:
    config = SearchConfig()
    waypoints = config.waypoints(*FIELD)
    assert len(waypoints) == 12
    left = SearchMemory(config, 1, robot_radius_m=0.25, field_size_m=FIELD)
    right = SearchMemory(config, 1, robot_radius_m=0.25, field_size_m=FIELD)
    at_left, at_right = np.array([-3.0, 0.0]), np.array([3.0, 0.0])
    goal_left = _goal(left, at_left, mates=[at_right]) + at_left
    goal_right = _goal(right, at_right, mates=[at_left]) + at_right
    assert goal_left[0] < 0 < goal_right[0]
    # Walking from goal to goal visits every waypoint, then starts again.
    visited = set()
    position = at_left
    for _ in range(40):
        goal = _goal(left, position) + position
        visited.add(tuple(np.round(goal, 6)))
        position = goal
    assert visited == {tuple(np.round(w, 6)) for w in waypoints}


def test_search_config_names_the_bad_field() -> None:
    with pytest.raises(ValueError, match="SearchConfig.spacing_m"):
        SearchConfig(spacing_m=0.0)


def test_the_nmpfc_searches_the_field_of_its_plant() -> None:
    # Built directly (not by from_env), the controller must still cover the scenario's field,
    # not a default one.
    scenario = dataclasses.replace(
        get_scenario("lost_ball"), field_width_m=12.0, field_height_m=10.0
    )
    plant = Plant.of(EnvConfig(), scenario)
    env = target_tracking_v3.parallel_env(scenario=scenario)
    controller = NMPFC(NMPFCConfig(), plant, env.layout)
    waypoints = controller.initial_state(1).search.waypoints
    assert len(waypoints) == 6 * 5
    np.testing.assert_allclose(waypoints.min(axis=0), (-5.0, -4.0))
    np.testing.assert_allclose(waypoints.max(axis=0), (5.0, 4.0))
