"""BatchedTargetTracking: world i seeded with seed + i plays as TargetTrackingEnv, bit for bit."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest
import torch

from envs import (
    CTEConfig,
    EnvConfig,
    RTDBConfig,
    Scenario,
    TargetMotion,
    get_scenario,
    list_scenarios,
)
from envs.env import TargetTrackingEnv
from envs.vector import (
    INFO_KEYS,
    BatchedSB3VecEnv,
    BatchedTargetTracking,
    make_batched_sb3_vec_env,
    make_sb3_vec_env,
)

NUM_ENVS = 3
SEED = 7
TIME_LIMIT_S = 2.4
STEPS = 150  # two episode ends of 60 steps in the window, and part of a third episode


def _chase(layout, observations: np.ndarray, rng: np.random.Generator) -> np.ndarray:
    """Full speed at the estimated ball (contacts), with a random turn and some random rows."""
    fields = layout.unpack(observations)
    c, s = fields["self_heading"][..., 0], fields["self_heading"][..., 1]
    dx, dy = fields["target_position"][..., 0], fields["target_position"][..., 1]
    forward, sideways = c * dx + s * dy, -s * dx + c * dy
    norm = np.maximum(np.hypot(forward, sideways), 1e-9)
    actions = np.stack(
        [forward / norm, sideways / norm, rng.uniform(-0.2, 0.2, norm.shape)], axis=-1
    )
    random_rows = rng.random(norm.shape) < 0.2
    actions[random_rows] = rng.uniform(-1.2, 1.2, (int(random_rows.sum()), 3))
    return actions


CASES = [(name, None) for name in list_scenarios()] + [
    ("paper_wall", EnvConfig(rtdb=RTDBConfig(latency_steps=2, drop_probability=0.3))),
    ("open_field", EnvConfig(rtdb=RTDBConfig(latency_steps=0))),
    ("paper_wall", EnvConfig(cte=CTEConfig(linear_algebra="lapack"))),  # v1's algebra
    ("team_of_n", EnvConfig(cte=CTEConfig(linear_algebra="lapack"))),
    ("random_walk", None),
    ("constant_velocity", None),
]


def _scenario(name: str) -> Scenario:
    if name in ("random_walk", "constant_velocity"):
        base = get_scenario("open_field")
        motion = TargetMotion(kind=name, velocity_mps=(0.6, -0.4), accel_std_mps2=2.0)
        return dataclasses.replace(base, name=name, target_motion=motion)
    return get_scenario(name)


@pytest.mark.parametrize(
    ("name", "config"), CASES, ids=[f"{n}-{i}" for i, (n, _) in enumerate(CASES)]
)
def test_each_world_plays_as_the_single_env(name: str, config: EnvConfig | None) -> None:
    scenario = dataclasses.replace(_scenario(name), time_limit_s=TIME_LIMIT_S)
    batched = BatchedTargetTracking(scenario, NUM_ENVS, config=config)
    singles = [TargetTrackingEnv(scenario, config=config) for _ in range(NUM_ENVS)]
    observations, infos = batched.reset(seed=SEED)
    assert observations.shape == (NUM_ENVS, batched.n_robots, batched.layout.size)
    assert observations.dtype == np.float32
    assert set(infos) == set(INFO_KEYS)
    agents = singles[0].possible_agents
    for i, single in enumerate(singles):
        single_obs, single_infos = single.reset(seed=SEED + i)
        for r, agent in enumerate(agents):
            np.testing.assert_array_equal(observations[i, r], single_obs[agent])
            for key, value in single_infos[agent].items():
                assert infos[key][i, r] == value, (key, i, r)
    rng = np.random.default_rng(0)
    contacts = 0
    episode_ends = 0
    chased = False
    for step in range(STEPS):
        chased |= bool(np.any(batched.layout.unpack(observations)["target_known"] > 0.5))
        actions = _chase(batched.layout, observations, rng)
        observations, rewards, terminations, truncations, infos = batched.step(actions)
        for i, single in enumerate(singles):
            out = single.step({agent: actions[i, r] for r, agent in enumerate(agents)})
            single_obs, single_rewards, single_term, single_trunc, single_infos = out
            for r, agent in enumerate(agents):
                where = (name, step, i, r)
                assert rewards[i, r] == single_rewards[agent], where
                assert terminations[i, r] == single_term[agent], where
                assert truncations[i, r] == single_trunc[agent], where
                flat = single_infos[agent]
                assert set(flat) == set(INFO_KEYS)
                for key, value in flat.items():
                    assert infos[key][i, r] == value, (key, *where)
                contacts += sum(
                    flat[f"contacts_{k}"] for k in ("robot_obstacle", "robot_robot", "robot_target")
                )
            if not single.agents:
                episode_ends += 1
                assert infos["_final_obs"][i]
                for r, agent in enumerate(agents):
                    np.testing.assert_array_equal(infos["final_obs"][i, r], single_obs[agent])
                single_obs, _ = single.reset()
            elif "_final_obs" in infos:
                assert not infos["_final_obs"][i]
            for r, agent in enumerate(agents):
                np.testing.assert_array_equal(observations[i, r], single_obs[agent])
    assert episode_ends == 2 * NUM_ENVS
    # The chase needs a ball to chase: in lost_ball and the maze nobody may know it yet.
    if chased:
        assert contacts > 0, f"no contact in the window of {name}"


def test_random_obstacles_are_drawn_per_world() -> None:
    batched = BatchedTargetTracking("cluttered", 3)
    batched.reset(seed=0)
    capsules = batched._batch.capsules
    assert not np.array_equal(capsules[0], capsules[1])
    assert not np.array_equal(capsules[1], capsules[2])


def test_same_seed_same_trajectory() -> None:
    runs = []
    for _ in range(2):
        batched = BatchedTargetTracking("paper_wall", 2)
        observations, _ = batched.reset(seed=3)
        rng = np.random.default_rng(1)
        trace = [observations]
        for _ in range(20):
            observations, rewards, *_ = batched.step(rng.uniform(-1, 1, (2, 2, 3)))
            trace += [observations, rewards]
        runs.append(trace)
    for a, b in zip(*runs, strict=True):
        np.testing.assert_array_equal(a, b)


@pytest.mark.parametrize(
    ("actions", "message"),
    [
        (np.zeros((2, 2, 2)), "shape"),
        (np.full((2, 2, 3), np.nan), r"actions\[0, 0\]"),
        ([["a"]], "numeric"),
    ],
)
def test_bad_actions_raise_and_keep_state(actions, message) -> None:
    batched = BatchedTargetTracking("paper_wall", 2)
    observations, _ = batched.reset(seed=0)
    with pytest.raises(ValueError, match=message):
        batched.step(actions)
    again, *_ = batched.step(np.zeros((2, 2, 3)))
    reference = BatchedTargetTracking("paper_wall", 2)
    reference.reset(seed=0)
    expected, *_ = reference.step(np.zeros((2, 2, 3)))
    np.testing.assert_array_equal(again, expected)


@pytest.mark.parametrize("num_envs", [0, -1, 1.5, True])
def test_bad_num_envs(num_envs) -> None:
    with pytest.raises(ValueError, match="num_envs"):
        BatchedTargetTracking("paper_wall", num_envs)


@pytest.mark.parametrize("seed", [[1, 2], "7", 1.5, [1, 2, 3, 4]])
def test_bad_seeds(seed) -> None:
    batched = BatchedTargetTracking("paper_wall", 3)
    with pytest.raises(ValueError, match="seed"):
        batched.reset(seed=seed)


def test_per_world_seeds() -> None:
    batched = BatchedTargetTracking("open_field", 2)
    by_list, _ = batched.reset(seed=[9, 4])
    single = TargetTrackingEnv("open_field")
    for i, seed in enumerate((9, 4)):
        observations, _ = single.reset(seed=seed)
        np.testing.assert_array_equal(by_list[i, 0], observations["robot_0"])


def test_terminate_on_contact_is_refused() -> None:
    from envs import RewardConfig

    config = EnvConfig(reward=RewardConfig(terminate_on_contact=True))
    with pytest.raises(ValueError, match="terminate_on_contact"):
        BatchedTargetTracking("paper_wall", 2, config=config)


def test_sb3_adapter_gives_the_rows_supersuit_gives() -> None:
    scenario = get_scenario("paper_wall", time_limit_s=0.4)  # 10 steps
    ours, theirs = BatchedSB3VecEnv(scenario, 2), make_sb3_vec_env(scenario, 2)
    assert ours.num_envs == theirs.num_envs == 4
    ours.seed(11)
    theirs.seed(11)
    np.testing.assert_array_equal(ours.reset(), theirs.reset())
    rng = np.random.default_rng(0)
    ends = 0
    for _ in range(25):
        actions = rng.uniform(-1, 1, (4, 3)).astype(np.float32)
        mine, reference = ours.step(actions), theirs.step(actions)
        for a, b in zip(mine[:3], reference[:3], strict=True):
            np.testing.assert_array_equal(a, b)
        assert mine[0].dtype == reference[0].dtype and mine[1].dtype == reference[1].dtype
        for row, (info, expected) in enumerate(zip(mine[3], reference[3], strict=True)):
            assert ("terminal_observation" in info) == ("terminal_observation" in expected)
            if "terminal_observation" in info:
                ends += 1
                np.testing.assert_array_equal(
                    info["terminal_observation"], expected["terminal_observation"]
                )
                assert info["TimeLimit.truncated"] == expected["TimeLimit.truncated"], row
    assert ends == 2 * 4


def test_ppo_through_the_batched_adapter_learns_what_it_learns_through_supersuit() -> None:
    from stable_baselines3 import PPO

    scenario = get_scenario("paper_wall", time_limit_s=1.0)
    parameters = []
    for venv in (make_batched_sb3_vec_env(scenario, 2), make_sb3_vec_env(scenario, 2)):
        model = PPO("MlpPolicy", venv, n_steps=32, batch_size=64, n_epochs=2, seed=3, device="cpu")
        model.learn(total_timesteps=256)
        parameters.append([p.detach().clone() for p in model.policy.parameters()])
    for a, b in zip(*parameters, strict=True):
        assert torch.equal(a, b)


def test_vec_monitor_reports_episodes() -> None:
    venv = make_batched_sb3_vec_env(get_scenario("open_field", time_limit_s=0.2), 2)  # 5 steps
    venv.seed(0)
    venv.reset()
    for _ in range(5):
        _, _, dones, infos = venv.step(np.zeros((venv.num_envs, 3), dtype=np.float32))
    assert dones.all()
    assert all(info["episode"]["l"] == 5 for info in infos)


@pytest.mark.parametrize("name", list_scenarios())
def test_the_closed_form_cte_stays_within_1e_9_of_lapacks(name: str) -> None:
    """v2's closed-form CTE (the batched env's default) against v1's LAPACK one (the single
    env's here). Random actions (not read from the observation), so the physics is the same bit
    for bit and only the estimate may differ; rewards and infos do not read it."""
    scenario = dataclasses.replace(_scenario(name), time_limit_s=TIME_LIMIT_S)
    batched = BatchedTargetTracking(scenario, NUM_ENVS)
    assert batched.config.cte.linear_algebra == "closed_form"
    lapack = EnvConfig(cte=CTEConfig(linear_algebra="lapack"))
    singles = [TargetTrackingEnv(scenario, config=lapack) for _ in range(NUM_ENVS)]
    batched.reset(seed=SEED)
    for i, single in enumerate(singles):
        single.reset(seed=SEED + i)
    agents = singles[0].possible_agents
    rng = np.random.default_rng(0)
    worst = 0.0
    for _ in range(STEPS):
        actions = rng.uniform(-1, 1, (NUM_ENVS, batched.n_robots, 3))
        observations, rewards, _, _, infos = batched.step(actions)
        for i, single in enumerate(singles):
            single_obs, single_rewards, _, _, single_infos = single.step(
                {agent: actions[i, r] for r, agent in enumerate(agents)}
            )
            for r, agent in enumerate(agents):
                assert rewards[i, r] == single_rewards[agent]
                for key, value in single_infos[agent].items():
                    assert infos[key][i, r] == value, key
            if not single.agents:
                single.reset()
                continue
            scale = 1.0 + np.abs(single.cte.state)
            worst = max(
                worst, float(np.max(np.abs(batched._tracks[1][i] - single.cte.state) / scale))
            )
            np.testing.assert_allclose(
                batched._tracks[2][i], single.cte.covariance, rtol=1e-9, atol=1e-12
            )
            for r, agent in enumerate(agents):
                np.testing.assert_allclose(
                    observations[i, r], single_obs[agent], rtol=1e-5, atol=1e-6
                )
    assert worst < 1e-9
