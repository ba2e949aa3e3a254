"""The simulated world and each robot's perception: omni robots, a ball, walls, cameras, RTDB, CTE.

Entry points: :mod:`envs.target_tracking_v3` (PettingZoo's module API), the PettingZoo registry
(``pettingzoo.make("parallel", "nmpfc/target_tracking-v3")``, also ``"aec"``),
``gymnasium.make("TargetTracking-v3")`` (one learned robot, teammates driven by a given policy;
``"envs:TargetTracking-v3"`` imports this package first, so it works from a fresh interpreter),
:class:`Scenario` and the scenario registry (:func:`list_scenarios`, :func:`get_scenario`),
:class:`EnvConfig`. The previous versions stay under their names (:mod:`envs.target_tracking_v2`,
``TargetTracking-v2``, ``nmpfc/target_tracking-v2``; :mod:`envs.target_tracking_v1`,
``TargetTracking-v1``, ``nmpfc/target_tracking-v1``) so that results run on them replay; older
ones (``target_tracking_v0``, ``TargetTracking-v0``) raise an error naming the current one, as
PettingZoo and Gymnasium do for their own environments.
"""

from __future__ import annotations

__distribution__ = "nmpfc-tracking"  # read by train.check_package_names

from envs import _numba_cache

_numba_cache.configure()  # before any module below defines a compiled kernel

import importlib
import re
from typing import TYPE_CHECKING

import gymnasium
import pettingzoo
from pettingzoo.utils.deprecated_module import DeprecatedModule

from envs.config import (
    CTEConfig,
    EnvConfig,
    PhysicsConfig,
    RewardConfig,
    RobotConfig,
    RTDBConfig,
    SensorConfig,
    TargetConfig,
)
from envs.cost import AVOIDANCE_FORMS, TERM_KEYS, CostParams
from envs.info_keys import CONTACT_INFO_KEYS, CONTACT_KINDS, COST_INFO_KEYS, INFO_KEYS
from envs.kinematics import OmniModel
from envs.layout import ObservationLayout
from envs.plant import Plant
from envs.scenario import (
    EVALUATION_START_JITTER_M,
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
from envs.scenarios import get_scenario, list_scenarios, resolve_scenario
from envs.sensing import NoiseModel
from envs.state import StateLayout

if TYPE_CHECKING:
    from envs import target_tracking_v1, target_tracking_v2, target_tracking_v3
    from envs.env import TargetTrackingEnv

# Loaded on first use: they build pymunk worlds, and code that only reads configs, scenarios,
# layouts or logged infos (train.metrics) should not import pymunk for them.
_LAZY = {
    "TargetTrackingEnv": "envs.env",
    "target_tracking_v1": "envs.target_tracking_v1",
    "target_tracking_v2": "envs.target_tracking_v2",
    "target_tracking_v3": "envs.target_tracking_v3",
}

GYMNASIUM_ID = "TargetTracking-v3"
PETTINGZOO_ID = "nmpfc/target_tracking-v3"
_ENTRY_POINTS = {  # version: (Gymnasium's, PettingZoo parallel's, PettingZoo AEC's)
    3: (
        "envs.gym_env:TargetTrackingGymEnv",
        "envs.target_tracking_v3:parallel_env",
        "envs.target_tracking_v3:env",
    ),
    2: (
        "envs.target_tracking_v2:gym_env",
        "envs.target_tracking_v2:parallel_env",
        "envs.target_tracking_v2:env",
    ),
    1: (
        "envs.target_tracking_v1:gym_env",
        "envs.target_tracking_v1:parallel_env",
        "envs.target_tracking_v1:env",
    ),
}

for _version, (_gym, _parallel, _aec) in _ENTRY_POINTS.items():
    if f"TargetTracking-v{_version}" not in gymnasium.registry:
        gymnasium.register(id=f"TargetTracking-v{_version}", entry_point=_gym)
    if f"nmpfc/target_tracking-v{_version}" not in pettingzoo.parallel_registry:
        pettingzoo.register("parallel", f"nmpfc/target_tracking-v{_version}", entry_point=_parallel)
    if f"nmpfc/target_tracking-v{_version}" not in pettingzoo.aec_registry:
        pettingzoo.register("aec", f"nmpfc/target_tracking-v{_version}", entry_point=_aec)


def __getattr__(name: str) -> object:
    if name in _LAZY:
        module = importlib.import_module(_LAZY[name])
        value = module if module.__name__ == f"envs.{name}" else getattr(module, name)
        globals()[name] = value
        return value
    # PettingZoo's convention: an older ``target_tracking_vN`` raises naming the current one.
    if re.fullmatch(r"target_tracking_v[0-9]+", name):
        return DeprecatedModule("target_tracking", name.rsplit("_v", 1)[1], 3)
    raise AttributeError(f"module 'envs' has no attribute {name!r}")


__all__ = [
    "AVOIDANCE_FORMS",
    "CONTACT_INFO_KEYS",
    "CONTACT_KINDS",
    "COST_INFO_KEYS",
    "GYMNASIUM_ID",
    "INFO_KEYS",
    "PETTINGZOO_ID",
    "CTEConfig",
    "CostParams",
    "Disc",
    "EVALUATION_START_JITTER_M",
    "EnvConfig",
    "MovingObstacle",
    "NoiseModel",
    "ObservationLayout",
    "OmniModel",
    "PhysicsConfig",
    "Plant",
    "Polygon",
    "RTDBConfig",
    "RandomMaze",
    "RandomObstacles",
    "RewardConfig",
    "RobotConfig",
    "RobotStart",
    "Scenario",
    "SensorConfig",
    "StateLayout",
    "TERM_KEYS",
    "TargetConfig",
    "TargetMotion",
    "TargetTrackingEnv",
    "Wall",
    "get_scenario",
    "list_scenarios",
    "resolve_scenario",
    "target_tracking_v1",
    "target_tracking_v2",
    "target_tracking_v3",
]
