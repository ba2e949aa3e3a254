"""The global state: layout, contents against the world, masks, and every form of the env."""

from __future__ import annotations

import dataclasses

import gymnasium
import numpy as np
import pytest

from envs import (
    Disc,
    EnvConfig,
    RewardConfig,
    RobotStart,
    Scenario,
    StateLayout,
    get_scenario,
    target_tracking_v3,
)
from envs.env import TargetTrackingEnv
from envs.vector import BatchedTargetTracking


def _zeros(env) -> dict[str, np.ndarray]:
    return {a: np.zeros(3, dtype=np.float32) for a in env.agents}


def test_layout_is_named_contiguous_and_sized_by_team_and_capsules():
    layout = StateLayout(max_team_size=4, max_obstacles=10)
    assert layout.size == 4 * (1 + 1 + 2 + 2 + 3) + 2 + 2 + 10 * (1 + 5 + 2) + 2
    stops = [s.stop for s in layout.slices.values()]
    starts = [s.start for s in layout.slices.values()]
    assert starts == [0, *stops[:-1]] and stops[-1] == layout.size
    with pytest.raises(ValueError, match="state has 3 entries"):
        layout.unpack(np.zeros(3))
    with pytest.raises(ValueError, match="max_team_size"):
        StateLayout(max_team_size=0, max_obstacles=1)


def test_state_holds_the_true_world(make_env, actions_for):
    env, _, _ = make_env("open_field")
    for _ in range(5):
        env.step(actions_for(env, (0.6, -0.2, 0.4)))
    state = env.state()
    assert state.dtype == np.float32 and state.shape == env.state_space.shape
    assert env.state_space.contains(state)
    fields = env.state_layout.unpack(state)
    world = env.world
    n, k = env.n_robots, len(world.capsules)
    np.testing.assert_array_equal(fields["robot_mask"], [1] * n + [0] * (8 - n))
    np.testing.assert_array_equal(fields["robot_active"][:n], 1)
    np.testing.assert_allclose(fields["robot_position"][:n], world.robot_pose[:, :2], rtol=1e-6)
    theta = world.robot_pose[:, 2]
    heading = np.stack([np.cos(theta), np.sin(theta)], axis=1)
    np.testing.assert_allclose(fields["robot_heading"][:n], heading, rtol=1e-6)
    np.testing.assert_allclose(fields["robot_velocity"][:n], world.robot_velocity, atol=1e-6)
    np.testing.assert_array_equal(fields["robot_position"][n:], 0)
    np.testing.assert_allclose(fields["target_position"], world.target_xy, rtol=1e-6)
    np.testing.assert_allclose(fields["target_velocity"], world.target_velocity, atol=1e-6)
    np.testing.assert_array_equal(fields["obstacle_mask"], [1] * k + [0] * (32 - k))
    np.testing.assert_allclose(fields["obstacle_capsule"][:k], world.capsules, rtol=1e-6)
    np.testing.assert_allclose(fields["time"], [0.2, env.scenario.time_limit_s - 0.2], rtol=1e-6)


def test_moving_obstacles_appear_with_their_velocity(make_env, actions_for):
    env, _, _ = make_env("moving_obstacles")
    for _ in range(10):
        env.step(actions_for(env))
    fields = env.state_layout.unpack(env.state())
    k = len(env.world.capsules)
    np.testing.assert_allclose(fields["obstacle_capsule"][:k], env.world.capsules, rtol=1e-6)
    np.testing.assert_allclose(
        fields["obstacle_velocity"][:k], env.world.capsule_velocity, atol=1e-6
    )
    assert np.abs(fields["obstacle_velocity"]).max() > 0


def test_a_terminated_robot_stays_in_the_state_marked_inactive(make_env):
    scenario = Scenario(
        robots=(RobotStart(x=-0.5, y=0.0), RobotStart(x=-3.0, y=2.0)),
        target_start=(3.0, 2.0),
        obstacles=(Disc(center=(0.0, 0.0), radius_m=0.2),),
    )
    config = EnvConfig(reward=RewardConfig(terminate_on_contact=True))
    env, _, _ = make_env(scenario, config=config)
    for _ in range(40):
        actions = _zeros(env)
        actions["robot_0"] = np.array([1.0, 0.0, 0.0], dtype=np.float32)
        *_, terminations, _, _ = env.step(actions)
        if terminations["robot_0"]:
            break
    assert env.agents == ["robot_1"]
    fields = env.state_layout.unpack(env.state())
    np.testing.assert_array_equal(fields["robot_mask"][:2], [1, 1])
    np.testing.assert_array_equal(fields["robot_active"][:2], [0, 1])


def test_state_is_read_only_with_respect_to_the_trajectory():
    observed, plain = (target_tracking_v3.parallel_env(scenario="paper_wall") for _ in range(2))
    first, _ = observed.reset(seed=3)
    second, _ = plain.reset(seed=3)
    for _ in range(20):
        observed.state()
        first, *_ = observed.step(_zeros(observed))
        second, *_ = plain.step(_zeros(plain))
    for agent in first:
        np.testing.assert_array_equal(first[agent], second[agent])


def test_state_is_deterministic_per_seed():
    def states(seed: int) -> np.ndarray:
        env = target_tracking_v3.parallel_env(scenario=get_scenario("cluttered"))
        env.reset(seed=seed)
        out = [env.state()]
        for _ in range(10):
            env.step({a: np.full(3, 0.5, dtype=np.float32) for a in env.agents})
            out.append(env.state())
        return np.stack(out)

    np.testing.assert_array_equal(states(11), states(11))
    assert not np.array_equal(states(11), states(12))


def test_state_space_depends_on_max_team_size_only_through_the_config():
    small = target_tracking_v3.parallel_env(
        scenario="open_field", config=EnvConfig(max_team_size=3, max_obstacles_in_state=8)
    )
    assert small.state_space.shape == (StateLayout(3, 8).size,)
    big = target_tracking_v3.parallel_env(scenario="team_of_n", n_robots=6)
    assert big.state_space.shape == target_tracking_v3.parallel_env().state_space.shape


def test_too_many_capsules_for_the_state_is_refused():
    with pytest.raises(ValueError, match="max_obstacles_in_state"):
        target_tracking_v3.parallel_env(
            scenario="paper_wall", config=EnvConfig(max_obstacles_in_state=2)
        )
    with pytest.raises(ValueError, match="max_obstacles_in_state"):
        EnvConfig(max_obstacles_in_state=0)


def test_state_before_reset_is_an_error():
    with pytest.raises(RuntimeError, match="reset"):
        target_tracking_v3.parallel_env().state()


def test_aec_and_gymnasium_forms_expose_the_same_state():
    parallel = target_tracking_v3.parallel_env(scenario="open_field")
    parallel.reset(seed=4)
    aec = target_tracking_v3.env(scenario="open_field")
    aec.reset(seed=4)
    assert aec.state_space == parallel.state_space
    np.testing.assert_array_equal(aec.state(), parallel.state())
    view = gymnasium.make("TargetTracking-v3", scenario="open_field", teammate_policy="zero")
    view.reset(seed=4)
    assert view.unwrapped.state_space == parallel.state_space
    np.testing.assert_array_equal(view.unwrapped.state(), parallel.state())


@pytest.mark.parametrize("name", ["paper_wall", "cluttered", "moving_obstacles", "team_of_n"])
def test_batched_state_is_each_worlds_state_bit_for_bit_across_episode_ends(name):
    scenario = dataclasses.replace(get_scenario(name), time_limit_s=1.2)
    batched = BatchedTargetTracking(scenario, 3)
    singles = [TargetTrackingEnv(scenario) for _ in range(3)]
    batched.reset(seed=5)
    for i, single in enumerate(singles):
        single.reset(seed=5 + i)
    assert batched.state_space == singles[0].state_space
    assert batched.state().shape == (3, batched.state_layout.size)
    assert batched.state().dtype == np.float32
    rng = np.random.default_rng(0)
    ends = 0
    for _ in range(70):
        actions = rng.uniform(-1, 1, (3, batched.n_robots, 3))
        _, _, _, _, infos = batched.step(actions)
        for i, single in enumerate(singles):
            single.step({a: actions[i, r] for r, a in enumerate(single.possible_agents)})
            if not single.agents:
                ends += 1
                assert infos["_final_obs"][i]
                np.testing.assert_array_equal(infos["final_state"][i], single.state())
                single.reset()
            np.testing.assert_array_equal(batched.state()[i], single.state())
    assert ends == 2 * 3


def test_batched_state_before_reset_is_an_error():
    with pytest.raises(RuntimeError, match="reset"):
        BatchedTargetTracking("open_field", 2).state()
