"""``target_tracking_v3``: the PettingZoo entry points, in PettingZoo's module convention.

>>> from envs import target_tracking_v3
>>> env = target_tracking_v3.parallel_env(scenario="team_of_n", n_robots=4, max_cycles=500)

``scenario`` is a registered name, a scenario JSON path, a dict or an :class:`envs.Scenario`;
``n_robots`` goes to scenarios whose builder takes it; ``max_cycles`` (PettingZoo's keyword)
sets the number of steps before truncation, replacing the scenario's ``time_limit_s``; ``config``
is an :class:`envs.EnvConfig` and ``render_mode`` ``"human"`` or ``"rgb_array"``. The three entry
points take the arguments of :class:`envs.env.TargetTrackingEnv`. :mod:`envs.target_tracking_v2`
(the CTE without track re-acquisition) and :mod:`envs.target_tracking_v1` (also on LAPACK) keep
the older versions for the results that ran on them.
"""

from __future__ import annotations

from typing import Any

from pettingzoo.utils import wrappers
from pettingzoo.utils.conversions import parallel_to_aec
from pettingzoo.utils.env import AECEnv

from envs.env import TargetTrackingEnv

parallel_env = TargetTrackingEnv
"""The environment as a :class:`pettingzoo.ParallelEnv` (its native form): the class itself,
whose signature the two AEC forms below take too."""


def raw_env(*args: Any, **kwargs: Any) -> AECEnv:
    """The AEC form, converted from the parallel env, without wrappers."""
    return parallel_to_aec(TargetTrackingEnv(*args, **kwargs))


def env(*args: Any, **kwargs: Any) -> AECEnv:
    """The AEC form with PettingZoo's standard wrappers (order enforcing)."""
    return wrappers.OrderEnforcingWrapper(raw_env(*args, **kwargs))
