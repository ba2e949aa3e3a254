"""The scenario registry, Scenario validation and its JSON form."""

from __future__ import annotations

import json
import math
import pkgutil

import numpy as np
import pytest

import envs.scenarios
from envs import (
    Disc,
    MovingObstacle,
    Polygon,
    RandomObstacles,
    RobotStart,
    Scenario,
    TargetMotion,
    Wall,
    get_scenario,
    list_scenarios,
)
from envs.scenarios import registered_modules

TWO_ROBOTS = (RobotStart(x=-2.0, y=0.0), RobotStart(x=2.0, y=0.0))


# -- registry ---------------------------------------------------------------------------------


def test_every_scenario_module_registers_a_scenario():
    modules = {
        f"{envs.scenarios.__name__}.{module.name}"
        for module in pkgutil.iter_modules(envs.scenarios.__path__)
    }
    assert modules, "no scenario modules found"
    forgot = sorted(modules - registered_modules())
    assert not forgot, f"scenario modules that register nothing: {forgot}"


def test_list_scenarios_is_sorted_and_holds_the_named_ones():
    names = list_scenarios()
    assert names == sorted(names)
    assert {
        "paper_wall",
        "open_field",
        "team_of_n",
        "cluttered",
        "moving_target",
        "moving_obstacles",
    } <= set(names)


@pytest.mark.parametrize("name", list_scenarios())
def test_every_scenario_builds_resets_and_steps(name, make_env, actions_for):
    scenario = get_scenario(name)
    assert isinstance(scenario, Scenario)
    env, observations, _ = make_env(scenario)
    assert set(observations) == set(env.possible_agents)
    for _ in range(5):
        observations, rewards, *_ = env.step(actions_for(env, (0.6, -0.2, 0.4)))
    assert all(np.all(np.isfinite(o)) for o in observations.values())
    assert all(np.isfinite(r) for r in rewards.values())


@pytest.mark.parametrize("name", list_scenarios())
def test_json_round_trip_of_every_scenario(name, tmp_path):
    scenario = get_scenario(name)
    path = tmp_path / f"{name}.json"
    scenario.to_json(path)
    json.loads(path.read_text())
    assert Scenario.from_json(path) == scenario


def test_json_round_trip_of_every_obstacle_and_motion_kind(tmp_path):
    scenario = Scenario(
        name="everything",
        field_width_m=10.0,
        field_height_m=7.0,
        robots=(RobotStart(x=-4.0, y=-3.0, theta=0.5), RobotStart(x=4.0, y=3.0, theta=-2.0)),
        target_start=(0.0, 0.5),
        target_motion=TargetMotion(
            kind="waypoints", waypoints=((1.0, 1.0), (-1.0, 1.0)), speed_mps=0.3
        ),
        obstacles=(
            Wall(a=(-1.0, -2.0), b=(1.0, -2.0), thickness_m=0.2),
            Disc(center=(3.0, 0.0), radius_m=0.4),
            Polygon(vertices=((-3.0, 1.0), (-2.0, 1.0), (-2.5, 2.0))),
        ),
        moving_obstacles=(
            MovingObstacle(radius_m=0.2, path=((2.0, 2.0), (2.0, -1.0)), mode="loop"),
        ),
        random_obstacles=RandomObstacles(count=2, radius_min_m=0.1, radius_max_m=0.2),
        time_limit_s=12.5,
        start_jitter_m=0.1,
    )
    path = tmp_path / "everything.json"
    scenario.to_json(path)
    assert Scenario.from_json(path) == scenario


def test_from_json_rejects_malformed_json(tmp_path):
    path = tmp_path / "broken.json"
    path.write_text("{ not json")
    with pytest.raises(ValueError, match="JSON"):
        Scenario.from_json(path)


# -- validation: errors name the field --------------------------------------------------------


def test_overlapping_robot_starts_are_rejected():
    with pytest.raises(ValueError, match=r"robots\[1\].*overlaps robots\[0\]"):
        Scenario(robots=(RobotStart(x=0.0, y=1.0), RobotStart(x=0.3, y=1.0)), target_start=(2, 2))


def test_robot_inside_a_wall_is_rejected():
    wall = Wall(a=(0.0, -1.0), b=(0.0, 1.0), thickness_m=0.1)
    with pytest.raises(ValueError, match=r"robots\[1\].*obstacle"):
        Scenario(
            robots=(RobotStart(x=-2.0, y=0.0), RobotStart(x=0.1, y=0.0)),
            target_start=(2.0, 2.0),
            obstacles=(wall,),
        )


def test_robot_inside_a_polygon_is_rejected():
    square = Polygon(vertices=((-1.0, -1.0), (1.0, -1.0), (1.0, 1.0), (-1.0, 1.0)))
    with pytest.raises(ValueError, match=r"robots\[0\]"):
        Scenario(robots=(RobotStart(x=0.0, y=0.0),), target_start=(3.0, 2.0), obstacles=(square,))


def test_robot_outside_the_field_is_rejected():
    with pytest.raises(ValueError, match=r"robots\[0\].*outside"):
        Scenario(robots=(RobotStart(x=5.0, y=0.0),), target_start=(0.0, 0.0))


def test_target_inside_an_obstacle_is_rejected():
    with pytest.raises(ValueError, match="target_start"):
        Scenario(
            robots=TWO_ROBOTS,
            target_start=(0.0, 0.0),
            obstacles=(Disc(center=(0.0, 0.0), radius_m=0.3),),
        )


def test_robot_on_the_target_is_rejected():
    with pytest.raises(ValueError, match=r"robots\[0\].*target"):
        Scenario(robots=(RobotStart(x=0.2, y=0.0),), target_start=(0.0, 0.0))


def test_robot_start_on_a_moving_obstacle_is_rejected():
    mover = MovingObstacle(radius_m=0.3, path=((-2.0, 0.0), (0.0, 2.0)))
    with pytest.raises(ValueError, match=r"robots\[0\]"):
        Scenario(robots=TWO_ROBOTS, target_start=(0.0, -1.0), moving_obstacles=(mover,))


def test_empty_team_is_rejected():
    with pytest.raises(ValueError, match="robots"):
        Scenario(robots=(), target_start=(0.0, 0.0))


@pytest.mark.parametrize(
    ("build", "field"),
    [
        (lambda: Scenario(robots=TWO_ROBOTS, field_width_m=-8.0), "field_width_m"),
        (lambda: Scenario(robots=TWO_ROBOTS, field_height_m=0.0), "field_height_m"),
        (lambda: Scenario(robots=TWO_ROBOTS, time_limit_s=-1.0), "time_limit_s"),
        (lambda: Scenario(robots=TWO_ROBOTS, robot_radius_m=math.nan), "robot_radius_m"),
        (lambda: Scenario(robots=TWO_ROBOTS, start_jitter_m=-0.1), "start_jitter_m"),
        (lambda: Disc(center=(0.0, 0.0), radius_m=-0.2), "Disc.radius_m"),
        (lambda: Wall(a=(0.0, 0.0), b=(1.0, 0.0), thickness_m=-0.1), "Wall.thickness_m"),
        (lambda: Wall(a=(0.0, math.inf), b=(1.0, 0.0)), "Wall.a"),
        (lambda: MovingObstacle(radius_m=0.0, path=((0.0, 0.0),)), "MovingObstacle.radius_m"),
        (lambda: RandomObstacles(count=-1), "RandomObstacles.count"),
        (lambda: RobotStart(x=math.nan, y=0.0), "RobotStart"),
        (lambda: Polygon(vertices=((0.0, 0.0), (1.0, 0.0))), "Polygon.vertices"),
    ],
)
def test_invalid_sizes_name_the_field(build, field):
    with pytest.raises(ValueError, match=field):
        build()


def test_unknown_target_motion_kind_is_rejected():
    with pytest.raises(ValueError, match="TargetMotion.kind"):
        TargetMotion(kind="teleport")


def test_waypoint_motion_needs_waypoints():
    with pytest.raises(ValueError, match="waypoints"):
        TargetMotion(kind="waypoints")


def _paper_wall_dict() -> dict:
    return get_scenario("paper_wall").to_dict()


def test_json_unknown_obstacle_kind_names_the_field():
    data = _paper_wall_dict()
    data["obstacles"][0]["kind"] = "cube"
    with pytest.raises(ValueError, match=r"obstacles\[0\]\.kind"):
        Scenario.from_dict(data)


def test_json_unknown_top_level_field_is_named():
    data = _paper_wall_dict()
    data["colour"] = "red"
    with pytest.raises(ValueError, match="colour"):
        Scenario.from_dict(data)


def test_json_unknown_nested_field_is_named():
    data = _paper_wall_dict()
    data["robots"][1]["z"] = 1.0
    with pytest.raises(ValueError, match=r"robots\[1\].*'z'"):
        Scenario.from_dict(data)


def test_json_unknown_motion_kind_names_the_field(tmp_path):
    data = _paper_wall_dict()
    data["target_motion"]["kind"] = "teleport"
    path = tmp_path / "bad.json"
    path.write_text(json.dumps(data))
    with pytest.raises(ValueError, match="target_motion.*kind"):
        Scenario.from_json(path)


@pytest.mark.parametrize(
    ("where", "value", "field"),
    [
        pytest.param("path", [1.0, 2.0], r"moving_obstacles\[0\]", id="path_of_numbers"),
        pytest.param("path", 5, r"moving_obstacles\[0\]", id="path_number"),
        pytest.param("robots", 3, "robots", id="robots_number"),
    ],
)
def test_json_malformed_values_raise_value_error_naming_the_field(where, value, field):
    data = get_scenario("moving_obstacles").to_dict()
    if where == "path":
        data["moving_obstacles"][0]["path"] = value
    else:
        data[where] = value
    with pytest.raises(ValueError, match=field):
        Scenario.from_dict(data)


# -- team_of_n -------------------------------------------------------------------------------


@pytest.mark.parametrize("n", range(1, 9))
def test_team_of_n_builds_n_robots(n):
    scenario = get_scenario("team_of_n", n_robots=n)
    assert scenario.n_robots == n


@pytest.mark.parametrize("n", range(1, 9))
def test_team_of_n_env_runs(n, make_env, actions_for):
    env, observations, _ = make_env(get_scenario("team_of_n", n_robots=n))
    assert len(observations) == n
    for _ in range(3):
        observations, rewards, *_ = env.step(actions_for(env, (0.5, 0.0, 0.0)))
    mate_mask = env.layout.unpack(observations["robot_0"])["mate_mask"]
    np.testing.assert_array_equal(mate_mask, [1.0] * (n - 1) + [0.0] * (8 - n))
    assert all(np.isfinite(r) for r in rewards.values())


@pytest.mark.parametrize("n", [0, 9, -1, 2.5])
def test_team_of_n_rejects_bad_sizes(n):
    with pytest.raises(ValueError, match="n_robots"):
        get_scenario("team_of_n", n_robots=n)


# -- get_scenario ----------------------------------------------------------------------------


def test_get_scenario_unknown_name():
    with pytest.raises(ValueError, match="no_such_scenario"):
        get_scenario("no_such_scenario")


def test_get_scenario_unknown_override():
    with pytest.raises(ValueError, match="n_wheels"):
        get_scenario("paper_wall", n_wheels=4)


def test_get_scenario_invalid_override_value_names_the_field():
    with pytest.raises(ValueError, match="time_limit_s"):
        get_scenario("paper_wall", time_limit_s=-3.0)


def test_get_scenario_overrides_scenario_fields_and_builder_options():
    scenario = get_scenario("paper_wall", start_jitter_m=0.3, time_limit_s=5.0)
    assert scenario.start_jitter_m == 0.3
    assert scenario.time_limit_s == 5.0
    assert get_scenario("cluttered", n_obstacles=3).random_obstacles.count == 3


def test_paper_wall_matches_the_paper():
    scenario = get_scenario("paper_wall")
    assert [(r.x, r.y) for r in scenario.robots] == [(2.2, -0.2), (-1.5, -0.2)]
    assert scenario.target_start == (0.0, -0.2)
    assert len(scenario.obstacles) == 1 and isinstance(scenario.obstacles[0], Wall)


# -- randomness from the reset seed ----------------------------------------------------------


def test_cluttered_obstacles_depend_on_the_reset_seed(make_env):
    env, _, _ = make_env("cluttered", seed=1)
    first = env.random_discs
    env.reset(seed=2)
    other = env.random_discs
    env.reset(seed=1)
    again = env.random_discs
    assert len(first) == len(other) == 6
    assert first != other
    assert first == again
    np.testing.assert_array_equal(
        env.world.capsules[-6:], np.array([d.capsules()[0] for d in again])
    )


def test_cluttered_obstacles_keep_clear_of_robots_and_target(make_env):
    env, _, _ = make_env("cluttered", seed=5)
    spec = env.scenario.random_obstacles
    robot_xy = env.world.robot_pose[:, 0:2]
    for disc in env.random_discs:
        centre = np.asarray(disc.center)
        gaps = np.hypot(*(robot_xy - centre).T) - disc.radius_m - env.scenario.robot_radius_m
        assert np.all(gaps >= spec.clearance_m - 1e-9)
        target_gap = np.hypot(*(env.world.target_xy - centre)) - disc.radius_m
        assert target_gap - env.scenario.target_radius_m >= spec.clearance_m - 1e-9


def test_start_jitter_moves_robots_within_the_radius(make_env):
    scenario = get_scenario("paper_wall", start_jitter_m=0.3)
    nominal = np.array([[r.x, r.y] for r in scenario.robots])
    env, _, _ = make_env(scenario, seed=3)
    starts = []
    for seed in range(8):
        env.reset(seed=seed)
        xy = env.world.robot_pose[:, 0:2]
        assert np.all(np.hypot(*(xy - nominal).T) <= 0.3 + 1e-9)
        assert scenario.placement_problem(xy, np.asarray(scenario.target_start)) is None
        starts.append(xy.copy())
    assert len({s.tobytes() for s in starts}) == 8


# -- scripted motion actually moves ----------------------------------------------------------


def test_moving_target_follows_its_waypoints(make_env, actions_for):
    env, _, _ = make_env("moving_target")
    start = env.world.target_xy.copy()
    for _ in range(50):
        env.step(actions_for(env))
    travelled = np.hypot(*(env.world.target_xy - start))
    # 2 s at 0.5 m/s towards (1.5, -1.0) along +x.
    assert travelled == pytest.approx(1.0, abs=0.15)
    assert env.world.target_xy[0] > start[0]


def test_moving_obstacles_move_and_report_their_velocity(make_env, actions_for, noise_off):
    env, _, _ = make_env("moving_obstacles", config=noise_off)
    start = env.world.capsules[-2:, 0:2].copy()
    for _ in range(25):
        env.step(actions_for(env))
    moved = np.hypot(*(env.world.capsules[-2:, 0:2] - start).T)
    np.testing.assert_allclose(moved, 0.4, atol=0.02)
    np.testing.assert_allclose(np.hypot(*env.world.capsule_velocity[-2:].T), 0.4, atol=1e-6)


# -- the maze ---------------------------------------------------------------------------------


def test_the_maze_is_drawn_from_the_reset_seed():
    from envs import target_tracking_v3

    env = target_tracking_v3.parallel_env(scenario="maze")
    env.reset(seed=3)
    first = env.random_discs
    env.reset(seed=4)
    other = env.random_discs
    env.reset(seed=3)
    assert env.random_discs == first
    assert other != first


@pytest.mark.parametrize(
    ("build", "field"),
    [
        (lambda: envs.RandomMaze(columns=0), "RandomMaze.columns"),
        (lambda: envs.RandomMaze(door_width_m=-1.0), "RandomMaze.door_width_m"),
        (lambda: envs.RandomMaze(extra_doors=-1), "RandomMaze.extra_doors"),
        (
            lambda: envs.RandomMaze(door_end_clearance_m=float("nan")),
            "RandomMaze.door_end_clearance_m",
        ),
    ],
)
def test_random_maze_names_the_bad_field(build, field):
    with pytest.raises(ValueError, match=field):
        build()


def test_a_maze_scenario_round_trips_through_json(tmp_path):
    scenario = get_scenario("maze")
    path = tmp_path / "maze.json"
    scenario.to_json(path)
    assert Scenario.from_json(path) == scenario
    data = json.loads(path.read_text())
    data["random_maze"]["rows"] = "two"
    with pytest.raises(ValueError, match="RandomMaze.rows"):
        Scenario.from_dict(data)


def test_the_random_walk_ball_stays_in_its_box_at_up_to_its_speed(make_env, actions_for):
    scenario = get_scenario("ball_random_walk", n_robots=2)
    motion = scenario.target_motion
    env, _, _ = make_env(scenario, seed=5)
    box = np.asarray(motion.bounce_half_extent_m)
    positions, speeds = [], []
    for _ in range(500):
        env.step(actions_for(env))
        positions.append(env.world.target_xy.copy())
        speeds.append(float(np.hypot(*env.world.target_velocity)))
    # A bounce turns the ball round at the edge, within one period of travel past it.
    overshoot = motion.max_speed_mps * env.config.control_period_s
    assert np.all(np.abs(positions) <= box + overshoot + 1e-6)
    assert np.max(np.abs(positions), axis=0).min() > 0.5 * box.min()
    assert max(speeds) <= motion.max_speed_mps + 1e-6
    assert np.mean(speeds) > 0.3


def test_the_moving_ball_family_takes_teams_of_two_to_four():
    for name in ("ball_waypoints", "ball_random_walk"):
        assert [get_scenario(name, n_robots=n).n_robots for n in (2, 3, 4)] == [2, 3, 4]
        with pytest.raises(ValueError, match="n_robots"):
            get_scenario(name, n_robots=5)
    with pytest.raises(ValueError, match="bounce_half_extent_m"):
        TargetMotion(kind="random_walk", bounce_half_extent_m=(1.0, 0.0))
