"""``target_tracking_v1``: the previous version, kept so that the results run on it replay.

v1 is v2 with the cooperative target estimator's linear algebra on LAPACK and BLAS
(:attr:`envs.config.CTEConfig.linear_algebra` ``"lapack"``) instead of the closed form: every
entry point here forces that field, whatever ``config`` says, and takes the arguments of
:mod:`envs.target_tracking_v2`'s. New code should use v2 (see the version history in
:mod:`envs.env`).
"""

from __future__ import annotations

import dataclasses
import inspect
from typing import Any

from pettingzoo.utils import wrappers
from pettingzoo.utils.conversions import parallel_to_aec
from pettingzoo.utils.env import AECEnv

from envs.config import EnvConfig
from envs.env import TargetTrackingEnv

NAME = "target_tracking_v1"
LINEAR_ALGEBRA = "lapack"
"""The CTE's algebra in v1."""


def v1_config(config: EnvConfig | None) -> EnvConfig:
    """``config`` (the default if None) with v1's CTE algebra."""
    config = EnvConfig() if config is None else config
    if not isinstance(config, EnvConfig):
        raise ValueError(f"config must be an EnvConfig or None, got {config!r}")
    return dataclasses.replace(
        config, cte=dataclasses.replace(config.cte, linear_algebra=LINEAR_ALGEBRA)
    )


def v1_arguments(function: Any, *args: Any, **kwargs: Any) -> inspect.BoundArguments:
    """``function``'s arguments bound from ``args`` and ``kwargs``, with ``config`` made v1's."""
    bound = inspect.signature(function).bind(*args, **kwargs)
    bound.arguments["config"] = v1_config(bound.arguments.get("config"))
    return bound


def parallel_env(*args: Any, **kwargs: Any) -> TargetTrackingEnv:
    """The environment as a :class:`pettingzoo.ParallelEnv`, v1."""
    bound = v1_arguments(TargetTrackingEnv, *args, **kwargs)
    env = TargetTrackingEnv(*bound.args, **bound.kwargs)
    env.metadata = {**env.metadata, "name": NAME}
    return env


def raw_env(*args: Any, **kwargs: Any) -> AECEnv:
    """The AEC form, converted from the parallel env, without wrappers."""
    return parallel_to_aec(parallel_env(*args, **kwargs))


def env(*args: Any, **kwargs: Any) -> AECEnv:
    """The AEC form with PettingZoo's standard wrappers (order enforcing)."""
    return wrappers.OrderEnforcingWrapper(raw_env(*args, **kwargs))


def gym_env(*args: Any, **kwargs: Any) -> Any:
    """The Gymnasium single-agent view (:class:`envs.gym_env.TargetTrackingGymEnv`), v1."""
    from envs.gym_env import TargetTrackingGymEnv

    bound = v1_arguments(TargetTrackingGymEnv, *args, **kwargs)
    return TargetTrackingGymEnv(*bound.args, **bound.kwargs)
