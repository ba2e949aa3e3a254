"""``target_tracking_v1``: the PettingZoo entry points, in PettingZoo's module convention.

>>> from envs import target_tracking_v1
>>> env = target_tracking_v1.parallel_env(scenario="team_of_n", n_robots=4, max_cycles=500)

``scenario`` is a registered name, a scenario JSON path, a dict or an :class:`envs.Scenario`;
``n_robots`` goes to scenarios whose builder takes it; ``max_cycles`` (PettingZoo's keyword)
sets the number of steps before truncation, replacing the scenario's ``time_limit_s``.
"""

from __future__ import annotations

from pettingzoo.utils import wrappers
from pettingzoo.utils.conversions import parallel_to_aec
from pettingzoo.utils.env import AECEnv

from envs.config import EnvConfig
from envs.env import TargetTrackingEnv
from envs.scenarios import ScenarioSpec


def parallel_env(
    scenario: ScenarioSpec = "paper_wall",
    render_mode: str | None = None,
    config: EnvConfig | None = None,
    max_cycles: int | None = None,
    n_robots: int | None = None,
) -> TargetTrackingEnv:
    """The environment as a :class:`pettingzoo.ParallelEnv` (its native form)."""
    return TargetTrackingEnv(
        scenario=scenario,
        render_mode=render_mode,
        config=config,
        max_cycles=max_cycles,
        n_robots=n_robots,
    )


def raw_env(
    scenario: ScenarioSpec = "paper_wall",
    render_mode: str | None = None,
    config: EnvConfig | None = None,
    max_cycles: int | None = None,
    n_robots: int | None = None,
) -> AECEnv:
    """The AEC form, converted from the parallel env, without wrappers."""
    return parallel_to_aec(parallel_env(scenario, render_mode, config, max_cycles, n_robots))


def env(
    scenario: ScenarioSpec = "paper_wall",
    render_mode: str | None = None,
    config: EnvConfig | None = None,
    max_cycles: int | None = None,
    n_robots: int | None = None,
) -> AECEnv:
    """The AEC form with PettingZoo's standard wrappers (order enforcing)."""
    return wrappers.OrderEnforcingWrapper(
        raw_env(scenario, render_mode, config, max_cycles, n_robots)
    )
