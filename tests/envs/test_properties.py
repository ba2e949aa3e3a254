"""Properties over random scenarios and absurd actions: never a NaN, always in the space."""

from __future__ import annotations

import numpy as np
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from hypothesis.extra.numpy import arrays

from envs import (
    COST_INFO_KEYS,
    Scenario,
    TargetMotion,
    get_scenario,
    list_scenarios,
    target_tracking_v3,
)

STEPS = 40
OPEN_ROBOTS = get_scenario("open_field").robots


def _target_motion_scenario(kind: str) -> Scenario:
    motion = {
        "kicked": TargetMotion(kind="kicked", velocity_mps=(1.2, -0.8)),
        "constant_velocity": TargetMotion(kind="constant_velocity", velocity_mps=(0.9, 0.6)),
        "random_walk": TargetMotion(kind="random_walk", accel_std_mps2=2.0, max_speed_mps=1.5),
    }[kind]
    return Scenario(name=kind, robots=OPEN_ROBOTS, target_start=(0.3, 0.2), target_motion=motion)


scenarios = st.one_of(
    st.integers(1, 8).map(lambda n: get_scenario("team_of_n", n_robots=n)),
    st.integers(0, 4).map(lambda count: get_scenario("cluttered", n_obstacles=count)),
    st.sampled_from(["moving_target", "moving_obstacles", "paper_wall", "open_field"]).map(
        get_scenario
    ),
    st.sampled_from(["kicked", "constant_velocity", "random_walk"]).map(_target_motion_scenario),
    st.floats(0.0, 0.4).map(lambda jitter: get_scenario("cluttered", start_jitter_m=jitter)),
)
action_values = st.one_of(
    st.floats(-1.0, 1.0),
    st.floats(-1e3, 1e3),
    st.sampled_from([-1e3, 1e3, -1.0, 1.0, 0.0]),
)


def _check_step_outputs(env, observations, rewards, infos):
    for agent, obs in observations.items():
        assert obs.dtype == np.float32
        assert np.all(np.isfinite(obs)), f"{agent}: non-finite observation {obs}"
        assert env.observation_space(agent).contains(obs)
    for agent, reward in rewards.items():
        assert np.isfinite(reward), f"{agent}: non-finite reward"
    for agent, info in infos.items():
        terms = np.array([info[k] for k in COST_INFO_KEYS])
        assert np.all(np.isfinite(terms)) and np.all(terms >= 0.0), f"{agent}: terms {terms}"
        assert np.isfinite(info["merged_covariance_det"])
        assert np.isfinite(info["distance_to_target_m"])


@settings(
    max_examples=25,
    deadline=None,
    suppress_health_check=[HealthCheck.too_slow, HealthCheck.data_too_large],
)
@given(scenario=scenarios, seed=st.integers(0, 2**31 - 1), data=st.data())
def test_no_nan_and_observations_in_space(scenario, seed, data):
    actions = data.draw(
        arrays(np.float64, (STEPS, scenario.n_robots, 3), elements=action_values), label="actions"
    )
    env = target_tracking_v3.parallel_env(scenario=scenario)
    observations, infos = env.reset(seed=seed)
    _check_step_outputs(env, observations, {}, infos)
    for step in range(STEPS):
        batch = {
            agent: actions[step, i]
            for i, agent in enumerate(env.possible_agents)
            if agent in env.agents
        }
        observations, rewards, _, _, infos = env.step(batch)
        _check_step_outputs(env, observations, rewards, infos)


@settings(max_examples=10, deadline=None)
@given(name=st.sampled_from(list_scenarios()), seed=st.integers(0, 2**31 - 1))
def test_robots_stay_inside_the_field(name, seed):
    env = target_tracking_v3.parallel_env(scenario=name)
    env.reset(seed=seed)
    rng = np.random.default_rng(seed)
    half = np.array([env.scenario.field_width_m, env.scenario.field_height_m]) / 2
    for _ in range(STEPS):
        env.step({a: rng.uniform(-1, 1, 3) * 10 for a in env.agents})
        xy = np.abs(env.world.robot_pose[:, 0:2])
        assert np.all(xy <= half - env.scenario.robot_radius_m + 0.02)
        assert np.all(np.abs(env.world.target_xy) <= half)
