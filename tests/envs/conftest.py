"""Shared helpers of the envs tests: env factories, constant actions, pose reading."""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

import numpy as np
import pytest

from envs import EnvConfig, Scenario, SensorConfig, target_tracking_v1
from envs.env import TargetTrackingEnv

NOISE_OFF = EnvConfig(sensor=SensorConfig(noise_enabled=False))
"""Exact camera observations: for tests that compare positions."""


def constant_actions(env: TargetTrackingEnv, action: Any = (0.0, 0.0, 0.0)) -> dict[str, Any]:
    """The same normalised action for every live agent."""
    return {agent: np.asarray(action, dtype=np.float32) for agent in env.agents}


def observed_pose(env: TargetTrackingEnv, observation: np.ndarray) -> np.ndarray:
    """``[x, y, theta]`` of the observing robot, read through the layout."""
    fields = env.layout.unpack(observation)
    cos_theta, sin_theta = fields["self_heading"]
    return np.array([*fields["self_position"], np.arctan2(sin_theta, cos_theta)], dtype=np.float64)


@pytest.fixture
def make_env() -> Callable[..., tuple[TargetTrackingEnv, dict, dict]]:
    """Factory: ``make_env(scenario, config=None, seed=0) -> (env, observations, infos)``."""
    created: list[TargetTrackingEnv] = []

    def make(
        scenario: str | Scenario = "paper_wall", config: EnvConfig | None = None, seed: int = 0
    ) -> tuple[TargetTrackingEnv, dict, dict]:
        env = target_tracking_v1.parallel_env(scenario=scenario, config=config)
        created.append(env)
        observations, infos = env.reset(seed=seed)
        return env, observations, infos

    yield make
    for env in created:
        env.close()


@pytest.fixture
def actions_for() -> Callable[..., dict[str, Any]]:
    """``actions_for(env, action=(0, 0, 0))``: the same action for every live agent."""
    return constant_actions


@pytest.fixture
def pose_of() -> Callable[[TargetTrackingEnv, np.ndarray], np.ndarray]:
    """``pose_of(env, observation)``: the observer's ``[x, y, theta]``."""
    return observed_pose


@pytest.fixture
def noise_off() -> EnvConfig:
    """An EnvConfig with exact camera observations."""
    return NOISE_OFF
