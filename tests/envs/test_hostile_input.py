"""Hostile and careless input (issue 15's reproducers): refused with a ValueError naming the field
or the path, never accepted to run wrongly, never a raw TypeError, OverflowError or the like."""

from __future__ import annotations

import dataclasses
import json
import math

import numpy as np
import pytest

from envs import EnvConfig, Scenario, get_scenario, target_tracking_v3
from envs.config import RewardConfig, SensorConfig
from envs.rendering import Renderer

PAPER_WALL = get_scenario("paper_wall").to_dict()


def _scenario(**changes):
    data = json.loads(json.dumps(PAPER_WALL))
    data.update(changes)
    return Scenario.from_dict(data)


def _robot(**changes):
    data = json.loads(json.dumps(PAPER_WALL))
    data["robots"][0].update(changes)
    return Scenario.from_dict(data)


def _pentagram(centre=(-2.5, 1.5), radius=0.8):
    return [
        [
            centre[0] + radius * math.cos(4 * math.pi * k / 5),
            centre[1] + radius * math.sin(4 * math.pi * k / 5),
        ]
        for k in range(5)
    ]


# -- scenario fields ---------------------------------------------------------------------------


@pytest.mark.parametrize(
    ("build", "field"),
    [
        (lambda: _scenario(time_limit_s=True), "time_limit_s"),
        (lambda: _robot(x=True), r"RobotStart\.x"),
        (lambda: _robot(theta=False), r"RobotStart\.theta"),
        (lambda: _scenario(name=None), "Scenario.name"),
        (lambda: _scenario(name=42), "Scenario.name"),
        (lambda: _scenario(name=["a"]), "Scenario.name"),
        (
            lambda: _scenario(obstacles=[{"kind": ["wall"], "a": [0, 0], "b": [1, 1]}]),
            r"obstacles\[0\]\.kind",
        ),
        (
            lambda: _scenario(obstacles=[{"kind": "polygon", "vertices": [1, [0, 0], [1, 0]]}]),
            r"Polygon\.vertices\[0\]",
        ),
        (lambda: _scenario(obstacles=[{"kind": "polygon", "vertices": 5}]), r"Polygon\.vertices"),
        (lambda: _scenario(field_width_m=10**400), "field_width_m"),
        (lambda: _scenario(field_width_m=1e39), "field_width_m"),
        (lambda: _scenario(time_limit_s=1e9), "time_limit_s"),
        (lambda: _scenario(target_start=[10, 0]), "target_start"),
        (
            lambda: _scenario(moving_obstacles=[{"radius_m": 0.2, "path": [[50, 50], [60, 60]]}]),
            r"moving_obstacles\[0\]\.path",
        ),
        (
            lambda: _scenario(
                moving_obstacles=[
                    {"radius_m": 0.2, "path": [[-3, -1.0], [-3, 1.0]], "speed_mps": 0.3},
                    {"radius_m": 0.2, "path": [[-3.2, 1.5], [-2.8, 1.5]]},
                ]
            ),
            r"moving_obstacles\[1\]\.path",
        ),
        (
            lambda: _scenario(target_motion={"kind": "waypoints", "waypoints": [[0, 0], [20, 0]]}),
            "target_motion.waypoints",
        ),
        (
            lambda: _scenario(random_obstacles={"count": 1, "radius_min_m": 5, "radius_max_m": 10}),
            "random_obstacles.radius_max_m",
        ),
        (lambda: _scenario(obstacles=[{"kind": "polygon", "vertices": _pentagram()}]), "winding"),
        (
            lambda: _scenario(obstacles=[{"kind": "disc", "center": [30, 0], "radius_m": 0.2}]),
            r"obstacles\[0\]",
        ),
        (lambda: _scenario(random_obstacles={"count": True}), "RandomObstacles.count"),
        (lambda: _scenario(target_motion={"kind": ["static"]}), "TargetMotion.kind"),
    ],
)
def test_bad_scenario_fields_are_refused_naming_the_field(build, field):
    with pytest.raises(ValueError, match=field):
        build()


def test_a_pentagram_is_refused_but_a_convex_pentagon_is_accepted():
    with pytest.raises(ValueError, match="winding number"):
        _scenario(obstacles=[{"kind": "polygon", "vertices": _pentagram()}])
    pentagon = [
        [-2.5 + 0.8 * math.cos(2 * math.pi * k / 5), 1.5 + 0.8 * math.sin(2 * math.pi * k / 5)]
        for k in range(5)
    ]
    assert len(_scenario(obstacles=[{"kind": "polygon", "vertices": pentagon}]).obstacles) == 1


def test_random_obstacles_that_cannot_be_placed_are_refused_naming_the_count():
    scenario = _scenario(random_obstacles={"count": 400})
    # Room in the state for 400 discs, so that placing them is what fails.
    config = EnvConfig(max_obstacles_in_state=512)
    env = target_tracking_v3.parallel_env(scenario=scenario, config=config)
    with pytest.raises(ValueError, match="random_obstacles.count"):
        env.reset(seed=0)


@pytest.mark.parametrize(
    ("content", "message"),
    [
        (b"\xff\xfe{", "not UTF-8"),
        (b"[" * 100_000, "nested too deeply"),
        (b"{" + b'"a": ' * 1 + b"1" * 5000 + b"}", "not valid JSON"),
        (b"{ not json", "not valid JSON"),
    ],
    ids=["bad-utf8", "deep", "huge-int", "syntax"],
)
def test_unreadable_scenario_files_are_refused_naming_the_path(tmp_path, content, message):
    path = tmp_path / "scenario.json"
    path.write_bytes(content)
    with pytest.raises(ValueError, match=message) as error:
        Scenario.from_json(path)
    assert str(path) in str(error.value)


def test_missing_or_directory_scenario_paths_are_clear(tmp_path):
    with pytest.raises(FileNotFoundError, match="no scenario file at"):
        Scenario.from_json(tmp_path / "missing.json")
    with pytest.raises(ValueError, match="is not a file"):
        Scenario.from_json(tmp_path)


# -- config fields -----------------------------------------------------------------------------


@pytest.mark.parametrize(
    ("build", "field"),
    [
        (lambda: RewardConfig(terminate_on_contact="False"), "terminate_on_contact"),
        (lambda: RewardConfig(terminate_on_contact=0), "terminate_on_contact"),
        (lambda: SensorConfig(noise_enabled="yes"), "noise_enabled"),
        (lambda: SensorConfig(robots_occlude=None), "robots_occlude"),
        (lambda: EnvConfig(robot={"mass_kg": 3}), "EnvConfig.robot"),
        (lambda: EnvConfig(control_period_s=True), "control_period_s"),
    ],
)
def test_bad_config_fields_are_refused_naming_the_field(build, field):
    with pytest.raises(ValueError, match=field):
        build()


def test_non_numbers_in_nested_models_are_refused_naming_the_field():
    from envs import CostParams, NoiseModel, OmniModel

    for build, field in [
        (lambda: OmniModel(wheel_base_m="0.2"), "wheel_base_m"),
        (lambda: OmniModel(control_upper=(1.5, 1.5)), "control_upper"),
        (lambda: OmniModel(wheel_angles_rad=None), "wheel_angles_rad"),
        (lambda: NoiseModel(radial_std_m="x"), "radial_std_m"),
        (lambda: CostParams(weight_distance=True), "weight_distance"),
    ]:
        with pytest.raises(ValueError, match=field):
            build()


# -- reset and actions -------------------------------------------------------------------------


@pytest.mark.parametrize("seed", [-1, 1.5, "3", True])
def test_bad_reset_seeds_are_refused(seed):
    env = target_tracking_v3.parallel_env()
    with pytest.raises(ValueError, match="seed"):
        env.reset(seed=seed)


def test_reset_options_are_refused_unless_a_dict_and_unknown_keys_are_not_silent():
    env = target_tracking_v3.parallel_env()
    with pytest.raises(ValueError, match="options"):
        env.reset(seed=0, options=["jitter"])
    with pytest.warns(UserWarning, match="jitter"):
        env.reset(seed=0, options={"jitter": 1.0})


@pytest.mark.parametrize(
    "bad",
    [
        np.array([0.1j, 0.0, 0.0]),
        ["0.1", "0.2", "0.3"],
        np.array([True, False, True]),
        [True, False, True],
    ],
    ids=["complex", "strings", "bool-array", "bool-list"],
)
def test_non_real_actions_are_refused_by_dtype(make_env, bad):
    env, _, _ = make_env("paper_wall")
    actions = {agent: np.zeros(3, dtype=np.float32) for agent in env.agents}
    actions["robot_1"] = bad
    with pytest.raises(ValueError, match="robot_1.*real numbers"):
        env.step(actions)


def _sampled_run(seed, steps=20):
    env = target_tracking_v3.parallel_env()
    observations, _ = env.reset(seed=seed)
    trajectory = [np.stack(list(observations.values()))]
    for _ in range(steps):
        actions = {agent: env.action_space(agent).sample() for agent in env.agents}
        observations, rewards, *_ = env.step(actions)
        trajectory.append(np.stack(list(observations.values())))
        trajectory.append(np.array(list(rewards.values())))
    return trajectory


def test_action_space_samples_are_seeded_by_reset():
    first, second = _sampled_run(7), _sampled_run(7)
    for a, b in zip(first, second, strict=True):
        np.testing.assert_array_equal(a, b)
    assert not np.array_equal(_sampled_run(8)[-1], first[-1])


def test_sampling_the_spaces_does_not_change_what_the_env_returns():
    actions = [np.full(3, 0.3, dtype=np.float32), np.full(3, -0.5, dtype=np.float32)]
    runs = []
    for sample in (False, True):
        env = target_tracking_v3.parallel_env()
        observations, _ = env.reset(seed=3)
        returned = [np.stack(list(observations.values()))]
        for _ in range(10):
            if sample:
                for agent in env.agents:
                    env.action_space(agent).sample()
                    env.observation_space(agent).sample()
            observations, rewards, *_ = env.step(dict(zip(env.agents, actions, strict=True)))
            returned += [np.stack(list(observations.values())), np.array(list(rewards.values()))]
        runs.append(returned)
    for a, b in zip(*runs, strict=True):
        np.testing.assert_array_equal(a, b)


# -- limits ------------------------------------------------------------------------------------


def test_the_largest_field_gives_finite_observations_and_a_capped_frame():
    from envs import RobotStart

    scenario = Scenario(
        field_width_m=1000.0,
        field_height_m=1000.0,
        robots=(RobotStart(x=-499.0, y=-499.0),),
        target_start=(499.0, 499.0),
    )
    env = target_tracking_v3.parallel_env(scenario=scenario, render_mode="rgb_array")
    observations, _ = env.reset(seed=0)
    for _ in range(3):
        assert all(np.isfinite(o).all() for o in observations.values())
        observations, *_ = env.step({"robot_0": np.ones(3, dtype=np.float32)})
    frame = env.render()
    assert max(frame.shape[:2]) <= 4096
    env.close()
    renderer = Renderer(
        dataclasses.replace(
            scenario,
            field_width_m=8.0,
            field_height_m=6.0,
            robots=(RobotStart(x=-2, y=0),),
            target_start=(0, 0),
        ),
        EnvConfig(),
        "rgb_array",
    )
    assert renderer.pixels_per_metre == 100.0


def test_the_batched_env_refuses_non_real_actions_and_negative_seeds():
    from envs.vector import BatchedTargetTracking

    batch = BatchedTargetTracking("paper_wall", num_envs=2)
    with pytest.raises(ValueError, match="non-negative"):
        batch.reset(seed=-1)
    batch.reset(seed=0)
    for bad in (np.full((2, 2, 3), "0.1"), np.ones((2, 2, 3), dtype=bool), np.ones((2, 2, 3)) * 1j):
        with pytest.raises(ValueError, match="real numbers"):
            batch.step(bad)
    batch.step(np.zeros((2, 2, 3), dtype=np.float32))
