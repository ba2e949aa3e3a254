"""PPO: started from a BC student it acts exactly like it; saved models load for the harness."""

from __future__ import annotations

import base64
import dataclasses
import json
import os
import pickle
import zipfile
from pathlib import Path

import numpy as np
import pytest
import torch
from stable_baselines3 import PPO

from baselines import PPOConfig, load_policy, make_ppo, ppo_student, train_ppo
from envs import EnvConfig, get_scenario, target_tracking_v3

TINY_PPO = PPOConfig(timesteps=32, n_steps=16, batch_size=32, n_epochs=1, num_envs=1)
SCENARIO = get_scenario("paper_wall", time_limit_s=0.4)


def test_init_from_copies_the_student(tiny_policy, tiny_demos):
    model = make_ppo(SCENARIO, EnvConfig(), TINY_PPO, init_from=tiny_policy)
    student = tiny_policy.policy.state_dict()
    for name, tensor in model.policy.state_dict().items():
        np.testing.assert_array_equal(tensor.numpy(), student[name].numpy(), err_msg=name)
    ppo_actions, _ = model.policy.predict(tiny_demos.observations, deterministic=True)
    # SB3 acts through torch, the student through the compiled mean: float32 rounding apart.
    np.testing.assert_allclose(
        ppo_actions, tiny_policy.predict(tiny_demos.observations)[0], atol=1e-6
    )


def test_saved_model_loads_as_a_controller_for_the_right_layout(tiny_policy, tiny_demos, tmp_path):
    model = train_ppo(SCENARIO, EnvConfig(), TINY_PPO, init_from=tiny_policy)
    model.save(tmp_path / "ppo.zip")
    env = target_tracking_v3.parallel_env()
    policy = load_policy(tmp_path / "ppo.zip", env, trust_pickle=True)
    expected, _ = model.policy.predict(tiny_demos.observations, deterministic=True)
    np.testing.assert_allclose(policy.predict(tiny_demos.observations)[0], expected, atol=1e-6)
    small = target_tracking_v3.parallel_env(config=EnvConfig(max_team_size=4))
    with pytest.raises(ValueError, match="trained for observation size 140"):
        load_policy(tmp_path / "ppo.zip", small, trust_pickle=True)
    raw = (tmp_path / "ppo.zip").read_bytes()
    (tmp_path / "truncated.zip").write_bytes(raw[: len(raw) // 2])
    with pytest.raises(ValueError, match="not a readable SB3 PPO model"):
        load_policy(tmp_path / "truncated.zip", small, trust_pickle=True)
    # The project's own format: the same actions, loaded weights-only.
    ppo_student(model, env.layout).save(tmp_path / "ppo.pt", kind="ppo")
    student = load_policy(tmp_path / "ppo.pt", env)
    np.testing.assert_allclose(student.predict(tiny_demos.observations)[0], expected, atol=1e-6)
    assert student.metadata["kind"] == "ppo"


class _RunsCode:
    """Unpickled, it creates the file at ``marker``: what a hostile model file can do."""

    def __init__(self, marker: Path) -> None:
        self.marker = marker

    def __reduce__(self):
        return (os.system, (f"touch {self.marker}",))


def test_a_zip_is_refused_without_trust_pickle_and_its_code_never_runs(tmp_path):
    model = make_ppo(SCENARIO, EnvConfig(), TINY_PPO)
    model.save(tmp_path / "ppo.zip")
    marker = tmp_path / "pwned"
    hostile = tmp_path / "hostile.zip"
    with zipfile.ZipFile(tmp_path / "ppo.zip") as source, zipfile.ZipFile(hostile, "w") as out:
        for item in source.infolist():
            content = source.read(item.filename)
            if item.filename == "data":
                data = json.loads(content)
                payload = base64.b64encode(pickle.dumps(_RunsCode(marker))).decode()
                data["policy_class"][":serialized:"] = payload
                content = json.dumps(data).encode()
            out.writestr(item, content)
    env = target_tracking_v3.parallel_env()
    for path in (hostile, tmp_path / "ppo.zip"):
        with pytest.raises(ValueError, match="trust-pickle"):
            load_policy(path, env)
    assert not marker.exists()


def test_init_from_another_layout_is_refused(tiny_policy):
    with pytest.raises(ValueError, match="init_from was trained for observation size 140"):
        make_ppo(SCENARIO, EnvConfig(max_team_size=4), TINY_PPO, init_from=tiny_policy)


def test_value_warmup_trains_the_critic_before_the_policy(tiny_policy, monkeypatch):
    snapshots = []
    learn = PPO.learn

    def recorded(self, *args, **kwargs):
        model = learn(self, *args, **kwargs)
        snapshots.append({k: v.clone() for k, v in self.policy.state_dict().items()})
        return model

    monkeypatch.setattr(PPO, "learn", recorded)
    config = dataclasses.replace(TINY_PPO, timesteps=64, value_warmup_timesteps=32)
    model = train_ppo(SCENARIO, EnvConfig(), config, init_from=tiny_policy)
    assert model.num_timesteps == 64 and len(snapshots) == 2
    start = tiny_policy.policy.state_dict()
    actor = [
        k for k in start if k.startswith(("mlp_extractor.policy_net", "action_net", "log_std"))
    ]
    critic = [k for k in start if k.startswith(("mlp_extractor.value_net", "value_net"))]
    assert actor and critic
    warmed, trained = snapshots
    assert all(torch.equal(warmed[k], start[k]) for k in actor)
    assert not all(torch.equal(warmed[k], start[k]) for k in critic)
    assert not all(torch.equal(trained[k], start[k]) for k in actor)


def test_value_warmup_must_leave_time_to_train_the_policy():
    with pytest.raises(ValueError, match="PPOConfig.value_warmup_timesteps"):
        PPOConfig(timesteps=100, value_warmup_timesteps=100)


def test_vec_env_choice(monkeypatch):
    from baselines import chosen_vec_env
    from envs import RewardConfig
    from envs.vector import BatchedSB3VecEnv, SeededSB3VecEnv

    scenario = get_scenario("paper_wall", time_limit_s=0.4)
    assert chosen_vec_env(EnvConfig(), PPOConfig()) == "batched"
    refused = EnvConfig(reward=RewardConfig(terminate_on_contact=True))
    assert chosen_vec_env(refused, PPOConfig()) == "supersuit"
    assert chosen_vec_env(EnvConfig(), PPOConfig(vec_env="supersuit")) == "supersuit"
    model = make_ppo(scenario, EnvConfig(), PPOConfig(num_envs=1))
    assert isinstance(model.get_env().unwrapped, BatchedSB3VecEnv)
    model = make_ppo(scenario, EnvConfig(), PPOConfig(num_envs=1, vec_env="supersuit"))
    assert isinstance(model.get_env().venv, SeededSB3VecEnv)  # under VecMonitor, as batched
    import baselines.ppo

    monkeypatch.setattr(baselines.ppo, "compiled_chipmunk_supported", lambda: False)
    assert chosen_vec_env(EnvConfig(), PPOConfig()) == "supersuit"
    with pytest.raises(ValueError, match="vec_env"):
        PPOConfig(vec_env="gpu")  # type: ignore[arg-type]
