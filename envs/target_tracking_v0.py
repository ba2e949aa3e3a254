"""``target_tracking_v0``: the PettingZoo entry points, in PettingZoo's module convention.

>>> from envs import target_tracking_v0
>>> env = target_tracking_v0.parallel_env(scenario="paper_wall")
"""

from __future__ import annotations

from typing import Any

from pettingzoo.utils import wrappers
from pettingzoo.utils.conversions import parallel_to_aec
from pettingzoo.utils.env import AECEnv

from envs.config import EnvConfig
from envs.env import TargetTrackingEnv
from envs.scenario import Scenario


def parallel_env(
    scenario: str | Scenario = "paper_wall",
    render_mode: str | None = None,
    config: EnvConfig | None = None,
) -> TargetTrackingEnv:
    """The environment as a :class:`pettingzoo.ParallelEnv` (its native form)."""
    return TargetTrackingEnv(scenario=scenario, render_mode=render_mode, config=config)


def raw_env(**kwargs: Any) -> AECEnv:
    """The AEC form, converted from the parallel env, without wrappers."""
    return parallel_to_aec(parallel_env(**kwargs))


def env(**kwargs: Any) -> AECEnv:
    """The AEC form with PettingZoo's standard wrappers (order enforcing)."""
    return wrappers.OrderEnforcingWrapper(raw_env(**kwargs))
