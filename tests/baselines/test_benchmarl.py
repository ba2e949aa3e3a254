"""The shipped BenchMARL task: its specs, and MAPPO (critic on the state) running on it.

Runs where the ``marl`` extra is installed (``make test-marl``); skipped elsewhere.
"""

from __future__ import annotations

from pathlib import Path

import pytest

pytest.importorskip(
    "benchmarl", reason="BenchMARL is not installed: the marl extra (make setup-marl) runs this"
)

import torch  # noqa: E402

from baselines.benchmarl import TargetTrackingTask, mappo_experiment  # noqa: E402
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
    experiment = mappo_experiment(
        TargetTrackingTask.of("open_field", max_cycles=40),
        frames=200,
        frames_per_batch=100,
        minibatch_size=50,
        minibatch_iters=2,
        save_folder=tmp_path,
        loggers=[],
    )
    # MAPPO's critic is centralised on the state, not on concatenated observations.
    assert experiment.algorithm.state_spec is not None
    before = [p.detach().clone() for p in experiment.policy.parameters()]
    experiment.run()
    assert experiment.total_frames == 200
    after = list(experiment.policy.parameters())
    assert any(not torch.equal(a, b) for a, b in zip(before, after, strict=True))
