"""One seed, one episode: bit-identical twins; another seed, another episode."""

from __future__ import annotations

import numpy as np
import pytest

from envs import COST_INFO_KEYS, Scenario, TargetMotion, get_scenario, target_tracking_v3

JITTERED = get_scenario("paper_wall", start_jitter_m=0.3)
"""Seeds matter here: start jitter, and camera noise (on by default)."""


def _run(scenario, seed: int, steps: int, action_seed: int = 7):
    """Observations ``(steps + 1, N, size)``, rewards ``(steps, N)`` and C terms of one episode."""
    env = target_tracking_v3.parallel_env(scenario=scenario)
    observations, _ = env.reset(seed=seed)
    rng = np.random.default_rng(action_seed)
    agents = env.possible_agents
    obs_log = [np.stack([observations[a] for a in agents])]
    reward_log, cost_log = [], []
    for _ in range(steps):
        actions = {a: rng.uniform(-1.0, 1.0, 3).astype(np.float32) for a in env.agents}
        observations, rewards, _, _, infos = env.step(actions)
        obs_log.append(np.stack([observations[a] for a in agents]))
        reward_log.append([rewards[a] for a in agents])
        cost_log.append([[infos[a][k] for k in COST_INFO_KEYS] for a in agents])
        if not env.agents:
            break
    return np.array(obs_log), np.array(reward_log), np.array(cost_log)


def test_same_seed_gives_bit_identical_episodes():
    first = _run(JITTERED, seed=123, steps=500)
    second = _run(JITTERED, seed=123, steps=500)
    assert first[0].shape == (501, 2, 140)
    for a, b in zip(first, second, strict=True):
        assert np.array_equal(a, b)


@pytest.mark.parametrize("name", ["cluttered", "moving_obstacles"])
def test_same_seed_gives_bit_identical_episodes_in_other_scenarios(name):
    first = _run(get_scenario(name, start_jitter_m=0.2), seed=9, steps=100)
    second = _run(get_scenario(name, start_jitter_m=0.2), seed=9, steps=100)
    for a, b in zip(first, second, strict=True):
        assert np.array_equal(a, b)


def test_random_walk_target_is_seeded():
    scenario = Scenario(
        robots=get_scenario("paper_wall").robots,
        target_start=(0.0, -1.5),
        target_motion=TargetMotion(kind="random_walk", accel_std_mps2=1.0),
    )
    first = _run(scenario, seed=4, steps=60)
    second = _run(scenario, seed=4, steps=60)
    other = _run(scenario, seed=5, steps=60)
    assert np.array_equal(first[0], second[0])
    assert not np.array_equal(first[0], other[0])


def test_different_seed_gives_a_different_episode():
    first, first_rewards, _ = _run(JITTERED, seed=123, steps=50)
    other, other_rewards, _ = _run(JITTERED, seed=124, steps=50)
    assert not np.array_equal(first[0], other[0]), "start jitter ignored the seed"
    assert not np.array_equal(first, other)
    assert not np.array_equal(first_rewards, other_rewards)


def test_noise_alone_depends_on_the_seed():
    paper = get_scenario("paper_wall")
    first, _, _ = _run(paper, seed=1, steps=5)
    other, _, _ = _run(paper, seed=2, steps=5)
    assert not np.array_equal(first, other), "camera noise ignored the seed"


def test_reset_with_the_same_seed_restarts_the_same_episode():
    env = target_tracking_v3.parallel_env(scenario=JITTERED)
    first, _ = env.reset(seed=42)
    rng = np.random.default_rng(0)
    for _ in range(20):
        env.step({a: rng.uniform(-1, 1, 3).astype(np.float32) for a in env.agents})
    again, _ = env.reset(seed=42)
    for agent in env.possible_agents:
        assert np.array_equal(first[agent], again[agent])


def test_reset_without_a_seed_continues_the_generator():
    env = target_tracking_v3.parallel_env(scenario=JITTERED)
    first, _ = env.reset(seed=42)
    second, _ = env.reset()
    assert not np.array_equal(first["robot_0"], second["robot_0"])
    twin = target_tracking_v3.parallel_env(scenario=JITTERED)
    twin.reset(seed=42)
    twin_second, _ = twin.reset()
    assert np.array_equal(second["robot_0"], twin_second["robot_0"])
