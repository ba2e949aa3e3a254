"""Shared helpers of the envs tests: env factories, constant actions, pose reading."""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

import numpy as np
import pytest

from envs import EnvConfig, Scenario, SensorConfig, target_tracking_v3
from envs.env import TargetTrackingEnv
from envs.geometry import capsule_clearance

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
        env = target_tracking_v3.parallel_env(scenario=scenario, config=config)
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


def unsound_state(env: TargetTrackingEnv) -> str | None:
    """What is physically wrong with the env's world now, or ``None``: a robot or the ball
    outside the field, or a robot's centre inside an obstacle (it tunnelled into it)."""
    world = env.world
    assert world is not None
    scenario = env.scenario
    half = np.array([scenario.field_width_m, scenario.field_height_m]) / 2
    polygons = [o for o in scenario.obstacles if hasattr(o, "contains")]
    for i, xy in enumerate(world.robot_pose[:, 0:2]):
        if np.any(np.abs(xy) > half):
            return f"robot_{i} at {xy} is outside the field"
        inside = capsule_clearance(xy, world.capsules) < 0
        if np.any(inside) or any(p.contains(xy) for p in polygons):
            return f"robot_{i} at {xy} has its centre inside an obstacle"
    if np.any(np.abs(world.target_xy) > half):
        return f"the ball at {world.target_xy} is outside the field"
    return None
