"""Bad actions and bad configuration are refused loudly, and a refused step changes nothing."""

from __future__ import annotations

import math

import numpy as np
import pytest

from envs import (
    CostParams,
    CTEConfig,
    EnvConfig,
    NoiseModel,
    OmniModel,
    RewardConfig,
    RobotConfig,
    RTDBConfig,
    SensorConfig,
    TargetConfig,
    get_scenario,
    target_tracking_v3,
)

GOOD = np.array([0.4, -0.2, 0.3], dtype=np.float32)


def _good_actions(env):
    return {agent: GOOD.copy() for agent in env.agents}


# -- actions -----------------------------------------------------------------------------------


@pytest.mark.parametrize("bad", [math.nan, math.inf, -math.inf])
def test_non_finite_action_names_the_agent(make_env, bad):
    env, _, _ = make_env("paper_wall")
    actions = _good_actions(env)
    actions["robot_1"] = np.array([0.0, bad, 0.0], dtype=np.float32)
    with pytest.raises(ValueError, match="robot_1"):
        env.step(actions)


def test_missing_action_names_the_agent(make_env):
    env, _, _ = make_env("paper_wall")
    actions = _good_actions(env)
    del actions["robot_1"]
    with pytest.raises(ValueError, match="robot_1"):
        env.step(actions)


def test_action_for_an_unknown_agent_raises(make_env):
    env, _, _ = make_env("paper_wall")
    actions = _good_actions(env)
    actions["robot_5"] = GOOD
    with pytest.raises(ValueError, match="robot_5"):
        env.step(actions)


@pytest.mark.parametrize(
    "bad",
    [np.zeros(2), np.zeros(4), np.zeros((3, 1)), np.zeros((1, 3)), 0.5, [], "fast", None],
    ids=["short", "long", "column", "row", "scalar", "empty", "string", "none"],
)
def test_malformed_action_names_the_agent(make_env, bad):
    env, _, _ = make_env("paper_wall")
    actions = _good_actions(env)
    actions["robot_0"] = bad
    with pytest.raises(ValueError, match="robot_0"):
        env.step(actions)


def test_actions_must_be_a_dict(make_env):
    env, _, _ = make_env("paper_wall")
    with pytest.raises(ValueError, match="dict"):
        env.step([GOOD, GOOD])


def test_out_of_range_actions_are_clipped(make_env):
    wild = {"robot_0": np.array([5.0, -7.0, 1e3]), "robot_1": np.array([-1e3, 0.5, -1.5])}
    tame = {"robot_0": np.array([1.0, -1.0, 1.0]), "robot_1": np.array([-1.0, 0.5, -1.0])}
    env, _, _ = make_env("paper_wall", seed=3)
    twin, _, _ = make_env("paper_wall", seed=3)
    for _ in range(10):
        got = env.step(wild)
        expected = twin.step(tame)
        for agent in env.possible_agents:
            assert np.array_equal(got[0][agent], expected[0][agent])
            assert got[1][agent] == expected[1][agent]
    last_action = env.layout.unpack(got[0]["robot_0"])["last_action"]
    np.testing.assert_array_equal(last_action, [1.0, -1.0, 1.0])


def test_step_before_reset_raises():
    env = target_tracking_v3.parallel_env()
    with pytest.raises(RuntimeError, match="reset"):
        env.step({a: GOOD for a in env.possible_agents})


def test_step_after_the_episode_ended_raises(make_env):
    env, _, _ = make_env(get_scenario("paper_wall", time_limit_s=0.08))
    env.step(_good_actions(env))
    env.step(_good_actions(env))
    assert env.agents == []
    with pytest.raises(RuntimeError, match="reset"):
        env.step({a: GOOD for a in env.possible_agents})


@pytest.mark.parametrize(
    "corrupt",
    [
        pytest.param(lambda a: a.__setitem__("robot_1", np.array([np.nan, 0, 0])), id="nan"),
        pytest.param(lambda a: a.pop("robot_0"), id="missing"),
        pytest.param(lambda a: a.__setitem__("robot_9", GOOD), id="unknown"),
        pytest.param(lambda a: a.__setitem__("robot_1", np.zeros(2)), id="shape"),
    ],
)
def test_a_rejected_step_does_not_corrupt_the_state(make_env, corrupt):
    env, _, _ = make_env("paper_wall", seed=11)
    twin, _, _ = make_env("paper_wall", seed=11)
    env.step(_good_actions(env))
    twin.step(_good_actions(twin))
    bad = _good_actions(env)
    corrupt(bad)
    with pytest.raises(ValueError):
        env.step(bad)
    for _ in range(5):
        got = env.step(_good_actions(env))
        expected = twin.step(_good_actions(twin))
        for agent in env.possible_agents:
            assert np.array_equal(got[0][agent], expected[0][agent])
            assert got[1][agent] == expected[1][agent]
            assert got[4][agent] == expected[4][agent]


# -- construction ------------------------------------------------------------------------------


INVALID_CONFIGS = [
    (lambda: RTDBConfig(drop_probability=1.5), "drop_probability"),
    (lambda: RTDBConfig(drop_probability=1.0), "drop_probability"),
    (lambda: RTDBConfig(drop_probability=-0.1), "drop_probability"),
    (lambda: RTDBConfig(latency_steps=-1), "latency_steps"),
    (lambda: RTDBConfig(latency_steps=1.5), "latency_steps"),
    (lambda: SensorConfig(range_m=-1.0), "range_m"),
    (lambda: SensorConfig(range_m=math.nan), "range_m"),
    (lambda: EnvConfig(physics_substeps=0), "physics_substeps"),
    (lambda: EnvConfig(physics_substeps=2.5), "physics_substeps"),
    (lambda: EnvConfig(control_period_s=0.0), "control_period_s"),
    (lambda: EnvConfig(solver_iterations=0), "solver_iterations"),
    (lambda: EnvConfig(max_team_size=0), "max_team_size"),
    (lambda: EnvConfig(max_obstacles_observed=0), "max_obstacles_observed"),
    (lambda: CTEConfig(gate_sigma=0.0), "gate_sigma"),
    (lambda: CTEConfig(max_position_variance_m2=-1.0), "max_position_variance_m2"),
    (lambda: RobotConfig(mass_kg=-25.0), "mass_kg"),
    (lambda: RobotConfig(friction=-0.5), "friction"),
    (lambda: TargetConfig(elasticity=1.5), "elasticity"),
    (lambda: TargetConfig(mass_kg=0.0), "mass_kg"),
    (lambda: RewardConfig(cost_scale=0.0), "cost_scale"),
    (lambda: RewardConfig(contact_penalty=-1.0), "contact_penalty"),
    (lambda: NoiseModel(radial_std_m=0.0), "radial_std_m"),
    (lambda: NoiseModel(tangential_std_per_m=-0.1), "tangential_std_per_m"),
    (lambda: OmniModel(max_wheel_speed_mps=0.0), "max_wheel_speed_mps"),
    (lambda: OmniModel(lag_tau_s=-0.1), "lag_tau_s"),
    (
        lambda: OmniModel(control_lower=(1.0, -1.0, -1.0), control_upper=(0.5, 1.0, 1.0)),
        "control_lower",
    ),
    (lambda: CostParams(position_coefficient=2.0), "position_coefficient"),
    (lambda: CostParams(weight_distance=-1.0), "weight_distance"),
    (lambda: CostParams(avoidance_form="quadratic"), "avoidance_form"),
]
NON_NUMERIC_CONFIGS = [
    (lambda: SensorConfig(range_m="5"), "range_m"),
    (lambda: RTDBConfig(drop_probability="0.5"), "drop_probability"),
    (lambda: TargetConfig(elasticity="high"), "elasticity"),
    (lambda: RobotConfig(friction="0.5"), "friction"),
]


def _params(cases):
    return [pytest.param(build, field, id=f"{i}-{field}") for i, (build, field) in enumerate(cases)]


@pytest.mark.parametrize(("build", "field"), _params(INVALID_CONFIGS))
def test_invalid_config_names_the_field(build, field):
    with pytest.raises(ValueError, match=field):
        build()


@pytest.mark.parametrize(("build", "field"), _params(NON_NUMERIC_CONFIGS))
def test_non_numeric_config_value_raises_value_error_naming_the_field(build, field):
    with pytest.raises(ValueError, match=field):
        build()


def test_team_larger_than_max_team_size_is_rejected():
    with pytest.raises(ValueError, match="max_team_size"):
        target_tracking_v3.parallel_env(
            scenario=get_scenario("team_of_n", n_robots=5), config=EnvConfig(max_team_size=4)
        )


def test_bad_env_arguments_are_rejected():
    with pytest.raises(ValueError, match="no_such_scenario"):
        target_tracking_v3.parallel_env(scenario="no_such_scenario")
    with pytest.raises(ValueError, match="scenario"):
        target_tracking_v3.parallel_env(scenario=42)
    with pytest.raises(ValueError, match="config"):
        target_tracking_v3.parallel_env(config={"physics_substeps": 4})
    with pytest.raises(ValueError, match="render_mode"):
        target_tracking_v3.parallel_env(render_mode="ascii")


def test_render_without_a_render_mode_raises(make_env):
    env, _, _ = make_env("paper_wall")
    with pytest.raises(ValueError, match="render_mode"):
        env.render()
