"""The simulated world and each robot's perception: omni robots, a ball, walls, cameras, RTDB, CTE.

Entry points: :mod:`envs.target_tracking_v0` (PettingZoo), ``gymnasium.make("TargetTracking-v0")``
(one learned robot, teammates driven by a given policy), :class:`Scenario` and the scenario
registry (:func:`list_scenarios`, :func:`get_scenario`), :class:`EnvConfig`.
"""

from __future__ import annotations

from envs import _numba_cache

_numba_cache.configure()  # before any module below defines a compiled kernel

import gymnasium

from envs import target_tracking_v0
from envs.config import (
    CTEConfig,
    EnvConfig,
    RewardConfig,
    RobotConfig,
    RTDBConfig,
    SensorConfig,
    TargetConfig,
)
from envs.cost_terms import AVOIDANCE_FORMS, TERM_KEYS, CostParams
from envs.env import TargetTrackingEnv
from envs.kinematics import OmniModel
from envs.layout import ObservationLayout
from envs.scenario import (
    Disc,
    MovingObstacle,
    Polygon,
    RandomMaze,
    RandomObstacles,
    RobotStart,
    Scenario,
    TargetMotion,
    Wall,
)
from envs.scenarios import get_scenario, list_scenarios
from envs.sensing import NoiseModel

if "TargetTracking-v0" not in gymnasium.registry:
    gymnasium.register(id="TargetTracking-v0", entry_point="envs.gym_env:TargetTrackingGymEnv")

__all__ = [
    "AVOIDANCE_FORMS",
    "CTEConfig",
    "CostParams",
    "Disc",
    "EnvConfig",
    "MovingObstacle",
    "NoiseModel",
    "ObservationLayout",
    "OmniModel",
    "Polygon",
    "RTDBConfig",
    "RandomMaze",
    "RandomObstacles",
    "RewardConfig",
    "RobotConfig",
    "RobotStart",
    "Scenario",
    "SensorConfig",
    "TERM_KEYS",
    "TargetConfig",
    "TargetMotion",
    "TargetTrackingEnv",
    "Wall",
    "get_scenario",
    "list_scenarios",
    "target_tracking_v0",
]
