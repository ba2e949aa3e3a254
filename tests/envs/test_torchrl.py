"""TorchRL's PettingZooWrapper on the env as shipped: specs, episode ends, the global state.

Runs where the ``marl`` extra is installed (``make test-marl``); skipped elsewhere.
"""

from __future__ import annotations

import pytest

torchrl = pytest.importorskip(
    "torchrl", reason="TorchRL is not installed: the marl extra (make setup-marl) runs this"
)

import torch  # noqa: E402
from torchrl.envs import PettingZooWrapper  # noqa: E402
from torchrl.envs.utils import check_env_specs  # noqa: E402

from envs import INFO_KEYS, target_tracking_v3  # noqa: E402

pytestmark = pytest.mark.filterwarnings("ignore:PettingZoo in TorchRL is tested")


def test_parallel_wrapper_passes_the_spec_check_and_runs_across_episode_ends():
    env = PettingZooWrapper(
        target_tracking_v3.parallel_env(scenario="paper_wall", max_cycles=50),
        return_state=True,
        seed=0,
    )
    check_env_specs(env)
    assert env.group_map == {"robot": ["robot_0", "robot_1"]}
    assert set(env.observation_spec["robot", "info"].keys()) == set(INFO_KEYS)
    rollout = env.rollout(120, break_when_any_done=False)
    assert rollout.batch_size == torch.Size([120])
    ends = rollout["next", "done"].squeeze(-1).nonzero().flatten().tolist()
    assert ends == [49, 99]
    truncated = rollout["next", "robot", "info", "TimeLimit.truncated"]
    assert truncated[[49, 99]].bool().all() and truncated.sum() == 4
    state = rollout["next", "state"]
    assert state.shape == (120, env._env.state_layout.size)
    # The state is the world's: robot 0's true position, read by name.
    layout = env._env.state_layout
    position = state[:, layout.slices["robot_position"]][:, 0:2]
    assert torch.all(position.abs() < 4.0) and position.std(dim=0).max() > 0
    time = state[:, layout.slices["time"]][:, 0]
    assert time[48].item() == pytest.approx(1.96) and time[50].item() == pytest.approx(0.04)
    # What a TorchRL critic reads is the env's own state(), bit for bit.
    assert torch.equal(state[-1], torch.as_tensor(env._env.state()))


def test_aec_wrapper_passes_the_spec_check_and_runs_across_episode_ends():
    env = PettingZooWrapper(
        target_tracking_v3.env(scenario="paper_wall", max_cycles=25),
        return_state=True,
        use_mask=True,
        seed=0,
    )
    check_env_specs(env)
    assert set(env.group_map) == {"robot_0", "robot_1"}
    rollout = env.rollout(120, break_when_any_done=False)
    assert rollout.batch_size == torch.Size([120])
    # One AEC step per robot turn: an episode of 25 cycles is 50 steps.
    ends = rollout["next", "done"].squeeze(-1).nonzero().flatten().tolist()
    assert ends == [49, 99]
    assert rollout["next", "state"].shape[-1] == env._env.unwrapped.state_layout.size
