"""The RL-library routes: Gymnasium and SB3 env checkers, SuperSuit vectorisation with SB3 PPO."""

from __future__ import annotations

import warnings
from typing import Any

import gymnasium
import numpy as np
import pytest
import supersuit as ss
from gymnasium.utils.env_checker import check_env as gym_check_env
from stable_baselines3 import PPO
from stable_baselines3.common.env_checker import check_env as sb3_check_env

import envs
from envs import INFO_KEYS, get_scenario, target_tracking_v3
from envs.gym_env import TargetTrackingGymEnv
from envs.vector import make_sb3_vec_env


@pytest.fixture(autouse=True)
def _quiet_unbounded_box_warnings():
    with warnings.catch_warnings():
        warnings.filterwarnings("ignore", message=".*Box observation space (min|max)imum.*")
        yield


def test_gymnasium_make_gives_the_learner_view():
    env = gymnasium.make("TargetTracking-v3", scenario="paper_wall", learner="robot_1")
    observation, info = env.reset(seed=3)
    assert observation.shape == env.observation_space.shape
    assert set(info) == set(INFO_KEYS)
    observation, reward, terminated, truncated, info = env.step(env.action_space.sample())
    assert np.isfinite(reward) and not terminated and not truncated


def test_gymnasium_env_checker_passes():
    gym_check_env(gymnasium.make("TargetTracking-v3", scenario="paper_wall").unwrapped)


def test_sb3_env_checker_passes():
    sb3_check_env(TargetTrackingGymEnv(scenario="open_field"), warn=True)


def test_unknown_learner_is_rejected():
    with pytest.raises(ValueError, match="learner"):
        TargetTrackingGymEnv(scenario="paper_wall", learner="robot_7")


def test_unknown_teammate_policy_is_rejected():
    with pytest.raises(ValueError, match="teammate_policy"):
        TargetTrackingGymEnv(scenario="paper_wall", teammate_policy="nobody")


def _vec_env(time_limit_s: float, num_envs: int = 1):
    return make_sb3_vec_env(get_scenario("paper_wall", time_limit_s=time_limit_s), num_envs)


def test_plain_supersuit_chain_lets_the_reset_infos_hide_the_timeout():
    # Why make_sb3_vec_env replaces SuperSuit's vector env: at an automatic reset, SuperSuit
    # merges the reset's infos (which carry every key) over the final step's.
    scenario = get_scenario("paper_wall", time_limit_s=0.2)
    vec = ss.pettingzoo_env_to_vec_env_v1(target_tracking_v3.parallel_env(scenario=scenario))
    vec = ss.concat_vec_envs_v1(vec, 1, num_cpus=0, base_class="stable_baselines3")
    vec.reset()
    for _ in range(5):
        _, _, dones, infos = vec.step(np.zeros((vec.num_envs, 3), dtype=np.float32))
    assert dones.all() and not any(info["TimeLimit.truncated"] for info in infos)
    assert all(info["time_s"] == 0.0 for info in infos)


def _infos_at_the_first_end(vec: Any, steps: int) -> list[dict[str, Any]]:
    """Reset ``vec``, step it ``steps`` times with zero actions, check that every episode ended
    at the last step, and return the infos of that step."""
    vec.reset()
    for _ in range(steps):
        _, _, dones, infos = vec.step(np.zeros((vec.num_envs, 3), dtype=np.float32))
    assert dones.all()
    return infos


def test_sb3_vec_env_keeps_the_final_step_infos_at_an_auto_reset():
    infos = _infos_at_the_first_end(_vec_env(time_limit_s=0.2), 5)
    for info in infos:
        assert set(INFO_KEYS) <= set(info)
        assert info["TimeLimit.truncated"] is True
        assert info["time_s"] == pytest.approx(0.2)
        assert info["episode"]["l"] == 5  # VecMonitor's episode record


def test_truncation_reaches_sb3_as_timelimit_truncated():
    infos = _infos_at_the_first_end(_vec_env(time_limit_s=0.4), 10)
    assert all(info.get("TimeLimit.truncated") for info in infos)
    assert all("terminal_observation" in info for info in infos)


def test_supersuit_parameter_sharing_trains_with_ppo():
    vec = _vec_env(time_limit_s=2.0, num_envs=2)
    assert vec.num_envs == 4  # 2 copies x 2 robots
    model = PPO("MlpPolicy", vec, n_steps=64, batch_size=128, n_epochs=1, seed=0, device="cpu")
    model.learn(total_timesteps=512)
    # VecMonitor fills the buffer behind rollout/ep_rew_mean (2 s = 50-step episodes).
    assert len(model.ep_info_buffer) > 0
    assert all(episode["l"] == 50 for episode in model.ep_info_buffer)
    action, _ = model.predict(vec.reset(), deterministic=True)
    assert action.shape == (vec.num_envs, 3)
    assert np.all(np.isfinite(action))


def test_seeded_vec_env_resets_reproducibly():
    first, second = _vec_env(time_limit_s=2.0), _vec_env(time_limit_s=2.0)
    first.seed(5)
    second.seed(5)
    np.testing.assert_array_equal(first.reset(), second.reset())


def test_namespaced_gymnasium_id_works_in_a_fresh_interpreter():
    import subprocess
    import sys

    script = (
        "import gymnasium\n"
        "env = gymnasium.make('envs:TargetTracking-v3', scenario='open_field', "
        "teammate_policy='zero', max_cycles=3)\n"
        "env.reset(seed=0)\n"
        "print(env.unwrapped.team.max_steps, env.unwrapped.state().shape)"
    )
    completed = subprocess.run(
        [sys.executable, "-c", script], capture_output=True, text=True, check=True
    )
    assert completed.stdout.split() == ["3", "(334,)"]


def test_old_gymnasium_version_names_the_new_one():
    with pytest.raises(gymnasium.error.DeprecatedEnv, match="TargetTracking-v3"):
        gymnasium.make("TargetTracking-v0")


def test_gymnasium_view_takes_the_scenario_as_a_dict():
    scenario = get_scenario("open_field", time_limit_s=0.4)
    env = gymnasium.make("TargetTracking-v3", scenario=scenario.to_dict(), teammate_policy="zero")
    assert env.unwrapped.team.scenario == scenario


def test_gymnasium_registration_is_idempotent():
    import importlib

    importlib.reload(envs)
    assert "TargetTracking-v3" in gymnasium.registry


def test_teammate_policies_by_registered_name_or_factory():
    from envs.gym_env import teammate_policy_names

    assert {"zero", "nmpfc", "apf"} <= set(teammate_policy_names())
    by_name = TargetTrackingGymEnv(scenario="open_field", teammate_policy="apf")
    assert {type(p).__name__ for p in by_name._policies.values()} == {"PotentialField"}
    built = []

    def factory(team):
        built.append(team)
        return by_name._policies["robot_1"]

    view = TargetTrackingGymEnv(scenario="open_field", teammate_policy=factory)
    assert len(built) == 2 and all(team is view.team for team in built)
    view.reset(seed=0)
    view.step(view.action_space.sample())
