"""The Controller protocol, the trivial policies and the per-agent runner."""

from __future__ import annotations

import numpy as np
import pytest

from controllers import Controller, Policy, RandomPolicy, ZeroPolicy, run_per_agent


def test_trivial_policies_satisfy_the_protocol():
    assert isinstance(ZeroPolicy(), Controller)
    assert isinstance(RandomPolicy(0), Controller)
    assert not isinstance(object(), Controller)


@pytest.mark.parametrize("policy", [ZeroPolicy(), RandomPolicy(0)])
def test_action_shapes_follow_the_observation(policy):
    single, state = policy.predict(np.zeros(10, dtype=np.float32))
    batch, _ = policy.predict(np.zeros((4, 10), dtype=np.float32))
    assert state is None
    assert single.shape == (3,) and batch.shape == (4, 3)
    assert single.dtype == np.float32 and np.all(np.abs(batch) <= 1.0)
    with pytest.raises(ValueError, match="observation"):
        policy.predict(np.zeros((2, 2, 10)))


def test_zero_policy_is_zero():
    np.testing.assert_array_equal(ZeroPolicy().predict(np.zeros((2, 5)))[0], np.zeros((2, 3)))


def test_random_policy_is_reproducible_from_its_seed():
    first = RandomPolicy(7)
    a = [first.predict(np.zeros(5))[0] for _ in range(3)]
    first.reset(seed=7)
    b = [first.predict(np.zeros(5))[0] for _ in range(3)]
    np.testing.assert_array_equal(a, b)
    first.reset()
    assert not np.array_equal(first.predict(np.zeros(5))[0], a[0])
    np.testing.assert_array_equal(RandomPolicy(7).predict(np.zeros(5))[0], a[0])


def test_run_per_agent_gives_each_live_agent_its_own_action():
    controllers = {"robot_0": ZeroPolicy(), "robot_1": RandomPolicy(1), "robot_2": ZeroPolicy()}
    observations = {"robot_0": np.zeros(5), "robot_1": np.zeros(5)}
    actions = run_per_agent(controllers, observations)
    assert set(actions) == {"robot_0", "robot_1"}
    np.testing.assert_array_equal(actions["robot_0"], np.zeros(3))
    np.testing.assert_array_equal(actions["robot_1"], RandomPolicy(1).predict(np.zeros(5))[0])
    with pytest.raises(ValueError, match="robot_3"):
        run_per_agent(controllers, {"robot_3": np.zeros(5)})


class _Doubling(Policy):
    """Twice the first three entries, with a counter as its recurrent state."""

    def _predict_batch(self, call):
        calls = (0 if call.state is None else call.state) + 1
        if call.episode_start is not None:
            calls = np.where(call.episode_start, 1, calls)
        return 2.0 * call.observations[:, :3], calls


def test_the_base_dispatches_clips_and_threads_the_state():
    policy = _Doubling(observation_size=4)
    observation = np.array([0.25, -0.75, 3.0, 9.0])
    action, state = policy.predict(observation)
    np.testing.assert_array_equal(action, np.array([0.5, -1.0, 1.0], dtype=np.float32))
    assert action.dtype == np.float32 and state == 1
    actions, state = policy.predict(np.stack([observation] * 2), state, np.array([True, False]))
    assert actions.shape == (2, 3)
    np.testing.assert_array_equal(state, [1, 2])
    with pytest.raises(ValueError, match=r"expected an observation \(4,\) or \(B, 4\)"):
        policy.predict(np.zeros(5))
    with pytest.raises(ValueError, match="episode_start must hold one flag per row"):
        policy.predict(np.zeros((2, 4)), episode_start=np.array([True]))
    assert isinstance(policy, Controller)
