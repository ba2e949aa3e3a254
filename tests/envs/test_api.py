"""PettingZoo's own API tests, plus the parts of the env's spec they do not check."""

from __future__ import annotations

import numpy as np
import pytest
from gymnasium import spaces
from pettingzoo.test import api_test, max_cycles_test, parallel_api_test

from envs import (
    CONTACT_INFO_KEYS,
    COST_INFO_KEYS,
    INFO_KEYS,
    TERM_KEYS,
    EnvConfig,
    RewardConfig,
    RobotStart,
    Scenario,
    Wall,
    get_scenario,
    list_scenarios,
    target_tracking_v3,
)
from tests import oracles

# Written out, not imported: another module builds batched envs keyed by these exact names.
DOCUMENTED_INFO_KEYS = (
    "cost_C",
    "cost_D",
    "cost_Or",
    "cost_P",
    "cost_M",
    "cost_Ob",
    "cost_CE",
    "contacts_robot_obstacle",
    "contacts_robot_robot",
    "contacts_robot_target",
    "distance_to_target_m",
    "merged_covariance_det",
    "target_visible",
    "time_s",
    "TimeLimit.truncated",
)
# PettingZoo warns about unbounded Boxes; ours is unbounded on purpose (relative positions, ages).
UNBOUNDED_BOX_WARNING = "ignore:Agent's m.* observation space value is .*infinity"


@pytest.mark.parametrize(
    "scenario",
    [
        pytest.param("paper_wall", id="paper_wall"),
        pytest.param(get_scenario("team_of_n", n_robots=3), id="team_of_3"),
    ],
)
def test_parallel_api(scenario):
    parallel_api_test(target_tracking_v3.parallel_env(scenario=scenario), num_cycles=100)


@pytest.mark.parametrize("name", list_scenarios())
def test_parallel_api_every_scenario(name):
    parallel_api_test(target_tracking_v3.parallel_env(scenario=name), num_cycles=30)


@pytest.mark.filterwarnings(UNBOUNDED_BOX_WARNING)
def test_aec_api():
    api_test(target_tracking_v3.env(), num_cycles=100)


def test_max_cycles():
    # PettingZoo's own test calls the module's parallel_env and env with max_cycles=N.
    max_cycles_test(target_tracking_v3)


def test_max_cycles_keyword_sets_the_truncation_step():
    env = target_tracking_v3.parallel_env(scenario="open_field", max_cycles=7)
    assert env.max_steps == 7
    env.reset(seed=0)
    for _ in range(6):
        *_, truncations, _ = env.step({a: np.zeros(3, dtype=np.float32) for a in env.agents})
        assert not any(truncations.values())
    *_, truncations, _ = env.step({a: np.zeros(3, dtype=np.float32) for a in env.agents})
    assert all(truncations.values()) and env.agents == []


@pytest.mark.parametrize("bad", [0, -3, 2.5, "10"])
def test_max_cycles_must_be_a_positive_integer(bad):
    with pytest.raises(ValueError, match="max_cycles"):
        target_tracking_v3.parallel_env(max_cycles=bad)


def test_n_robots_goes_to_scenarios_that_take_it():
    env = target_tracking_v3.parallel_env(scenario="team_of_n", n_robots=5)
    assert env.possible_agents == [f"robot_{i}" for i in range(5)]
    aec = target_tracking_v3.env(scenario="team_of_n", n_robots=3)
    assert aec.possible_agents == ["robot_0", "robot_1", "robot_2"]
    with pytest.raises(ValueError, match="n_robots"):
        target_tracking_v3.parallel_env(scenario="paper_wall", n_robots=3)


def test_scenario_as_dict_or_json_path(tmp_path):
    scenario = get_scenario("open_field")
    path = tmp_path / "field.json"
    scenario.to_json(path)
    for spec in (scenario.to_dict(), str(path), path):
        assert target_tracking_v3.parallel_env(scenario=spec).scenario == scenario
    with pytest.raises(ValueError, match="does not exist"):
        target_tracking_v3.parallel_env(scenario=str(tmp_path / "missing.json"))
    with pytest.raises(ValueError, match="n_robots"):
        target_tracking_v3.parallel_env(scenario=scenario.to_dict(), n_robots=4)


def test_pettingzoo_registry_makes_both_forms():
    import pettingzoo

    parallel = pettingzoo.make("parallel", "nmpfc/target_tracking-v3", scenario="open_field")
    assert isinstance(parallel, pettingzoo.ParallelEnv)
    assert parallel.possible_agents == ["robot_0", "robot_1", "robot_2"]
    aec = pettingzoo.make("aec", "nmpfc/target_tracking_v3", max_cycles=5)
    assert isinstance(aec, pettingzoo.AECEnv)
    assert aec.unwrapped.max_steps == 5


def test_old_version_raises_naming_the_new_one():
    from pettingzoo.utils.deprecated_module import DeprecatedEnv

    import envs

    with pytest.raises(DeprecatedEnv, match="target_tracking_v3"):
        envs.target_tracking_v0.parallel_env()
    with pytest.raises(AttributeError):
        envs.no_such_thing  # noqa: B018


def test_spaces_are_returned_by_identity():
    env = target_tracking_v3.parallel_env()
    for agent in env.possible_agents:
        assert env.observation_space(agent) is env.observation_space(agent)
        assert env.action_space(agent) is env.action_space(agent)
    env.reset(seed=0)
    for agent in env.agents:
        assert env.observation_space(agent) is env.observation_space(agent)
        assert env.action_space(agent) is env.action_space(agent)


def test_space_of_unknown_agent_raises():
    env = target_tracking_v3.parallel_env()
    with pytest.raises(ValueError, match="robot_7"):
        env.observation_space("robot_7")
    with pytest.raises(ValueError, match="robot_7"):
        env.action_space("robot_7")


def test_action_space_is_normalised_box():
    env = target_tracking_v3.parallel_env()
    space = env.action_space("robot_0")
    assert isinstance(space, spaces.Box)
    assert space.shape == (3,)
    assert space.dtype == np.float32
    np.testing.assert_array_equal(space.low, -1.0)
    np.testing.assert_array_equal(space.high, 1.0)


def test_agent_names_and_metadata():
    env = target_tracking_v3.parallel_env(scenario=get_scenario("team_of_n", n_robots=5))
    assert env.possible_agents == [f"robot_{i}" for i in range(5)]
    assert env.metadata["name"] == "target_tracking_v3"
    assert env.agents == []
    env.reset(seed=0)
    assert env.agents == env.possible_agents


def test_observation_dtype_shape_and_space(make_env, actions_for):
    env, observations, _ = make_env("paper_wall")
    assert env.layout.size == 140
    for _ in range(3):
        assert set(observations) == set(env.possible_agents)
        for agent, obs in observations.items():
            assert obs.dtype == np.float32
            assert obs.shape == (env.layout.size,)
            assert env.observation_space(agent).shape == (env.layout.size,)
            assert env.observation_space(agent).contains(obs)
        observations, *_ = env.step(actions_for(env, (0.5, 0.2, -0.3)))


def test_info_keys_are_the_documented_flat_keys():
    assert INFO_KEYS == DOCUMENTED_INFO_KEYS
    assert COST_INFO_KEYS == tuple(f"cost_{term}" for term in TERM_KEYS)
    assert CONTACT_INFO_KEYS == DOCUMENTED_INFO_KEYS[7:10]


def _check_info(info: dict) -> None:
    # Exactly these keys, in this order, with these types: specs are built from the first infos.
    assert tuple(info) == DOCUMENTED_INFO_KEYS
    assert all(type(info[k]) is float and np.isfinite(info[k]) for k in COST_INFO_KEYS)
    assert all(type(info[k]) is int and info[k] >= 0 for k in CONTACT_INFO_KEYS)
    assert type(info["distance_to_target_m"]) is float
    assert type(info["merged_covariance_det"]) is float
    assert info["merged_covariance_det"] > 0
    assert type(info["target_visible"]) is bool
    assert type(info["time_s"]) is float
    assert type(info["TimeLimit.truncated"]) is bool


def test_infos_from_reset_and_step_have_the_documented_keys(make_env, actions_for):
    env, _, infos = make_env("paper_wall")
    assert set(infos) == set(env.possible_agents)
    for info in infos.values():
        _check_info(info)
        assert info["time_s"] == 0.0
    for step in range(1, 4):
        *_, infos = env.step(actions_for(env, (0.3, 0.0, 0.1)))
        for info in infos.values():
            _check_info(info)
            assert info["time_s"] == pytest.approx(0.04 * step)


def test_info_distance_and_merged_covariance_are_true_state(make_env, actions_for):
    env, _, _ = make_env("open_field")
    *_, infos = env.step(actions_for(env, (0.5, 0.0, 0.0)))
    robot_xy = env.world.robot_pose[:, 0:2]
    target_xy = env.world.target_xy
    for i, agent in enumerate(env.possible_agents):
        expected = float(np.hypot(*(target_xy - robot_xy[i])))
        assert infos[agent]["distance_to_target_m"] == pytest.approx(expected, abs=1e-9)
    merged = oracles.merged_covariance(robot_xy, target_xy, env.config.sensor.noise)
    for agent in env.possible_agents:
        assert infos[agent]["merged_covariance_det"] == pytest.approx(np.linalg.det(merged))


def test_rewards_are_finite_floats_for_live_agents(make_env, actions_for):
    env, _, _ = make_env("paper_wall")
    _, rewards, terminations, truncations, _ = env.step(actions_for(env, (1.0, 0.0, 0.0)))
    assert set(rewards) == set(terminations) == set(truncations) == set(env.possible_agents)
    assert all(isinstance(r, float) and np.isfinite(r) for r in rewards.values())


def test_truncation_at_the_time_limit(make_env, actions_for):
    env, _, _ = make_env("paper_wall")
    assert env.scenario.time_limit_s == 30.0
    steps = 0
    while True:
        _, _, terminations, truncations, infos = env.step(actions_for(env))
        steps += 1
        assert not any(terminations.values())
        for info in infos.values():
            _check_info(info)
        if steps < 750:
            assert not any(truncations.values()), f"truncated early at step {steps}"
            assert not any(info["TimeLimit.truncated"] for info in infos.values())
            assert env.agents == env.possible_agents
        else:
            assert all(truncations.values())
            assert set(truncations) == set(env.possible_agents)
            assert all(info["TimeLimit.truncated"] for info in infos.values())
            break
    assert steps == 750
    assert env.agents == []
    with pytest.raises(RuntimeError):
        env.step({})
    env.reset(seed=1)
    assert env.agents == env.possible_agents


TERMINATE = EnvConfig(reward=RewardConfig(terminate_on_contact=True))


def test_parallel_api_with_terminate_on_contact():
    # Eight robots under random actions touch each other soon: agents leave one by one.
    env = target_tracking_v3.parallel_env(
        scenario=get_scenario("team_of_n", n_robots=8), config=TERMINATE
    )
    parallel_api_test(env, num_cycles=300)


@pytest.mark.filterwarnings(UNBOUNDED_BOX_WARNING)
def test_aec_api_with_terminate_on_contact():
    env = target_tracking_v3.env(scenario=get_scenario("team_of_n", n_robots=8), config=TERMINATE)
    api_test(env, num_cycles=300)


def test_contact_terminates_only_that_robot(make_env, actions_for):
    scenario = Scenario(
        robots=(RobotStart(x=-1.0, y=0.0), RobotStart(x=-3.3, y=2.4), RobotStart(x=3.0, y=-2.0)),
        target_start=(3.0, 2.0),
        obstacles=(Wall(a=(0.0, -1.0), b=(0.0, 1.0)),),
    )
    env, _, _ = make_env(scenario, config=TERMINATE)
    for _ in range(50):
        actions = actions_for(env, (0.1, 0.0, 0.0))
        actions["robot_0"] = np.array([1.0, 0.0, 0.0], dtype=np.float32)
        observations, rewards, terminations, truncations, infos = env.step(actions)
        if terminations["robot_0"]:
            break
    assert terminations == {"robot_0": True, "robot_1": False, "robot_2": False}
    assert infos["robot_0"]["contacts_robot_obstacle"] > 0
    # A termination is not a timeout, whatever the step.
    assert infos["robot_0"]["TimeLimit.truncated"] is False
    assert env.agents == ["robot_1", "robot_2"]
    observations, rewards, terminations, truncations, infos = env.step(actions_for(env))
    assert set(observations) == set(rewards) == set(terminations) == {"robot_1", "robot_2"}
    with pytest.raises(ValueError, match="robot_0"):
        env.step({a: np.zeros(3, dtype=np.float32) for a in env.possible_agents})
