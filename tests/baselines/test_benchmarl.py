"""The shipped BenchMARL task: its specs, and MAPPO (critic on the state) running on it.

Runs where the ``marl`` extra is installed (``make test-marl``); skipped elsewhere.
"""

from __future__ import annotations

import dataclasses
from pathlib import Path

import pytest

pytest.importorskip(
    "benchmarl", reason="BenchMARL is not installed: the marl extra (make setup-marl) runs this"
)

import torch  # noqa: E402
from benchmarl.algorithms import MappoConfig  # noqa: E402
from benchmarl.experiment import Experiment, ExperimentConfig  # noqa: E402
from benchmarl.models.mlp import MlpConfig  # noqa: E402

from baselines.benchmarl import TargetTrackingTask  # noqa: E402
from envs import INFO_KEYS, StateLayout  # noqa: E402

pytestmark = pytest.mark.filterwarnings("ignore::UserWarning", "ignore::DeprecationWarning")


def test_task_specs_have_one_robot_group_a_state_and_the_flat_infos():
    task = TargetTrackingTask.of("team_of_n", n_robots=4, max_cycles=30)
    env = task.get_env_fun(num_envs=1, continuous_actions=True, seed=0, device="cpu")()
    assert task.group_map(env) == {"robot": [f"robot_{i}" for i in range(4)]}
    assert task.max_steps(env) == 30
    assert task.state_spec(env)["state"].shape == (StateLayout(8, 32).size,)
    assert task.observation_spec(env)["robot", "observation"].shape == (4, 140)
    assert set(task.info_spec(env)["robot", "info"].keys()) == set(INFO_KEYS)
    assert task.action_spec(env)["robot", "action"].shape == (4, 3)


def test_bad_task_config_fails_at_construction_naming_the_problem():
    with pytest.raises(ValueError, match="unknown key"):
        TargetTrackingTask(config={"scenario": "open_field", "robots": 3})
    with pytest.raises(ValueError, match="n_robots"):
        TargetTrackingTask.of("paper_wall", n_robots=3)


def test_mappo_runs_on_the_task_with_no_user_code(tmp_path: Path):
    config = dataclasses.replace(
        ExperimentConfig.get_from_yaml(),
        max_n_frames=200,
        on_policy_collected_frames_per_batch=100,
        on_policy_n_envs_per_worker=1,
        on_policy_minibatch_size=50,
        on_policy_n_minibatch_iters=2,
        evaluation=False,
        render=False,
        loggers=[],
        create_json=False,
        save_folder=str(tmp_path),
        checkpoint_interval=0,
        checkpoint_at_end=False,
        sampling_device="cpu",
        train_device="cpu",
        buffer_device="cpu",
    )
    experiment = Experiment(
        task=TargetTrackingTask.of("open_field", max_cycles=40),
        algorithm_config=MappoConfig.get_from_yaml(),
        model_config=MlpConfig.get_from_yaml(),
        critic_model_config=MlpConfig.get_from_yaml(),
        seed=0,
        config=config,
    )
    # MAPPO's critic is centralised on the state, not on concatenated observations.
    assert experiment.algorithm.state_spec is not None
    before = [p.detach().clone() for p in experiment.policy.parameters()]
    experiment.run()
    assert experiment.total_frames == 200
    after = list(experiment.policy.parameters())
    assert any(not torch.equal(a, b) for a, b in zip(before, after, strict=True))
