"""Line of sight on hand-built geometry: walls, discs, polygons, movers and teammates occlude."""

from __future__ import annotations

import numpy as np
import pytest

from envs import (
    Disc,
    EnvConfig,
    MovingObstacle,
    Polygon,
    RobotStart,
    Scenario,
    SensorConfig,
    Wall,
)

BALL = (1.0, 0.0)
WATCHER = RobotStart(x=-2.0, y=0.0)
"""robot_0: looks along y = 0 at the ball, 3 m away."""
BYSTANDER = RobotStart(x=-3.3, y=2.4)
"""robot_1: out of the way in a corner (the env needs no more than one robot, but see
test_scenarios.py::test_team_of_n_env_runs[1])."""


def _scenario(*obstacles, robots=(WATCHER, BYSTANDER), moving=()) -> Scenario:
    return Scenario(robots=robots, target_start=BALL, obstacles=obstacles, moving_obstacles=moving)


def _visible(make_env, scenario: Scenario, config: EnvConfig | None = None) -> list[bool]:
    env, observations, infos = make_env(scenario, config=config)
    visible = [infos[a]["target_visible"] for a in env.possible_agents]
    in_obs = [bool(env.layout.unpack(observations[a])["target_visible"][0]) for a in env.agents]
    assert visible == in_obs
    return visible


def test_open_line_is_visible(make_env):
    assert _visible(make_env, _scenario())[0]


@pytest.mark.parametrize(
    "obstacle",
    [
        pytest.param(Wall(a=(-0.5, -1.0), b=(-0.5, 1.0), thickness_m=0.1), id="wall"),
        pytest.param(Wall(a=(-0.5, 0.02), b=(-0.5, 1.0), thickness_m=0.1), id="wall_end"),
        pytest.param(Disc(center=(-0.5, 0.0), radius_m=0.2), id="disc"),
        pytest.param(Polygon(vertices=((-0.7, -0.3), (-0.3, -0.3), (-0.5, 0.3))), id="polygon"),
    ],
)
def test_obstacle_in_the_line_blocks_sight(make_env, obstacle):
    assert not _visible(make_env, _scenario(obstacle))[0]


@pytest.mark.parametrize(
    "obstacle",
    [
        pytest.param(Wall(a=(-0.5, 0.2), b=(-0.5, 1.0), thickness_m=0.1), id="wall_above"),
        pytest.param(Disc(center=(-0.5, 0.35), radius_m=0.3), id="disc_beside"),
    ],
)
def test_obstacle_beside_the_line_does_not_block(make_env, obstacle):
    assert _visible(make_env, _scenario(obstacle))[0]


def test_removing_the_wall_restores_sight(make_env):
    wall = Wall(a=(-0.5, -1.0), b=(-0.5, 1.0), thickness_m=0.1)
    assert not _visible(make_env, _scenario(wall))[0]
    assert _visible(make_env, _scenario())[0]


def test_still_moving_obstacle_blocks_sight(make_env):
    mover = MovingObstacle(radius_m=0.2, path=((-0.5, 0.0),), speed_mps=0.0)
    assert not _visible(make_env, _scenario(moving=(mover,)))[0]


def test_teammate_in_the_line_blocks_sight(make_env):
    robots = (WATCHER, RobotStart(x=-0.6, y=0.0))
    assert _visible(make_env, _scenario(robots=robots)) == [False, True]


def test_teammate_does_not_block_when_robots_do_not_occlude(make_env):
    robots = (WATCHER, RobotStart(x=-0.6, y=0.0))
    config = EnvConfig(sensor=SensorConfig(robots_occlude=False))
    assert _visible(make_env, _scenario(robots=robots), config) == [True, True]


def test_teammate_beside_the_line_does_not_block(make_env):
    robots = (WATCHER, RobotStart(x=-0.6, y=0.4))
    assert _visible(make_env, _scenario(robots=robots)) == [True, True]


@pytest.mark.parametrize(
    ("range_m", "seen"), [(2.5, False), (2.99, False), (3.01, True), (6.0, True)]
)
def test_range_limits_sight(make_env, range_m, seen):
    config = EnvConfig(sensor=SensorConfig(range_m=range_m))
    assert _visible(make_env, _scenario(), config)[0] is seen


def test_paper_wall_robot_0_knows_the_hidden_ball_through_the_rtdb(make_env):
    env, observations, infos = make_env("paper_wall", seed=0)
    assert infos["robot_0"]["target_visible"] is False
    assert infos["robot_1"]["target_visible"] is True
    fields = env.layout.unpack(observations["robot_0"])
    assert fields["target_visible"][0] == 0.0
    assert fields["target_known"][0] == 1.0
    estimate = fields["self_position"] + fields["target_position"]
    # robot_1 sees the ball from 1.5 m: radial std 0.08 m, tangential 0.04 m.
    assert np.hypot(*(estimate - env.world.target_xy)) < 0.35
    np.testing.assert_allclose(fields["target_covariance"][[0, 2]], [0.08**2, 0.04**2], rtol=0.05)


def test_paper_wall_estimate_is_exact_without_noise(make_env, noise_off):
    env, observations, _ = make_env("paper_wall", config=noise_off)
    for agent in env.possible_agents:
        fields = env.layout.unpack(observations[agent])
        estimate = fields["self_position"] + fields["target_position"]
        np.testing.assert_allclose(estimate, env.world.target_xy, atol=1e-5)


def test_paper_wall_hidden_robot_keeps_the_track_while_blocked(make_env, actions_for):
    env, observations, infos = make_env("paper_wall", seed=0)
    for _ in range(10):
        observations, _, _, _, infos = env.step(actions_for(env))
        assert infos["robot_0"]["target_visible"] is False
        fields = env.layout.unpack(observations["robot_0"])
        assert fields["target_known"][0] == 1.0
        # Fed by robot_1 through the RTDB, at most one period (the default latency) old.
        assert fields["target_unseen_time"][0] <= 0.04 + 1e-6
        estimate = fields["self_position"] + fields["target_position"]
        assert np.hypot(*(estimate - env.world.target_xy)) < 0.35


def test_nobody_sees_the_ball_means_no_track(make_env, actions_for):
    wall = Wall(a=(-0.5, -1.5), b=(-0.5, 1.5), thickness_m=0.1)
    robots = (WATCHER, RobotStart(x=-2.0, y=-1.0))
    env, observations, infos = make_env(_scenario(wall, robots=robots))
    assert not any(info["target_visible"] for info in infos.values())
    for agent in env.possible_agents:
        fields = env.layout.unpack(observations[agent])
        assert fields["target_known"][0] == 0.0
        np.testing.assert_array_equal(fields["target_position"], 0.0)
    observations, *_ = env.step(actions_for(env))
    fields = env.layout.unpack(observations["robot_0"])
    assert fields["target_known"][0] == 0.0
