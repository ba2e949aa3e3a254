"""An older env version: the current env with some of its CTE's fields forced.

Each version after v1 changed only defaults of :class:`envs.config.CTEConfig` (the version
history in :mod:`envs.env`), so an older version is the current env whose entry points force
that version's values of those fields, whatever ``config`` says, and keep the rest of the
config. :mod:`envs.target_tracking_v2` and :mod:`envs.target_tracking_v1` each build one
:class:`PinnedVersion` and export its entry points.
"""

from __future__ import annotations

import dataclasses
import inspect
from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

from pettingzoo.utils import wrappers
from pettingzoo.utils.conversions import parallel_to_aec
from pettingzoo.utils.env import AECEnv

from envs.config import CTEConfig, EnvConfig
from envs.env import TargetTrackingEnv


@dataclass(frozen=True)
class PinnedVersion:
    """A version's name and the CTE fields its entry points force."""

    name: str
    """PettingZoo's ``metadata["name"]`` of the version's envs, ``target_tracking_vN``."""
    cte_fields: Mapping[str, Any]
    """:class:`envs.config.CTEConfig` field names and the values the version forces."""

    def __post_init__(self) -> None:
        known = {field.name for field in dataclasses.fields(CTEConfig)}
        unknown = sorted(set(self.cte_fields) - known)
        if unknown:
            raise ValueError(f"cte_fields names no CTEConfig field: {unknown}")

    def config(self, config: EnvConfig | None) -> EnvConfig:
        """``config`` (the default if None) with this version's CTE fields."""
        config = EnvConfig() if config is None else config
        if not isinstance(config, EnvConfig):
            raise ValueError(f"config must be an EnvConfig or None, got {config!r}")
        return dataclasses.replace(config, cte=dataclasses.replace(config.cte, **self.cte_fields))

    def arguments(self, function: Any, *args: Any, **kwargs: Any) -> inspect.BoundArguments:
        """``function``'s arguments bound from ``args`` and ``kwargs``, ``config`` made this
        version's."""
        bound = inspect.signature(function).bind(*args, **kwargs)
        bound.arguments["config"] = self.config(bound.arguments.get("config"))
        return bound

    def parallel_env(self, *args: Any, **kwargs: Any) -> TargetTrackingEnv:
        """The environment as a :class:`pettingzoo.ParallelEnv`, in this version; the arguments
        of :class:`envs.env.TargetTrackingEnv`."""
        bound = self.arguments(TargetTrackingEnv, *args, **kwargs)
        env = TargetTrackingEnv(*bound.args, **bound.kwargs)
        env.metadata = {**env.metadata, "name": self.name}
        return env

    def raw_env(self, *args: Any, **kwargs: Any) -> AECEnv:
        """The AEC form, converted from the parallel env, without wrappers."""
        return parallel_to_aec(self.parallel_env(*args, **kwargs))

    def env(self, *args: Any, **kwargs: Any) -> AECEnv:
        """The AEC form with PettingZoo's standard wrappers (order enforcing)."""
        return wrappers.OrderEnforcingWrapper(self.raw_env(*args, **kwargs))

    def gym_env(self, *args: Any, **kwargs: Any) -> Any:
        """The Gymnasium single-agent view (:class:`envs.gym_env.TargetTrackingGymEnv`), in
        this version."""
        from envs.gym_env import TargetTrackingGymEnv

        bound = self.arguments(TargetTrackingGymEnv, *args, **kwargs)
        return TargetTrackingGymEnv(*bound.args, **bound.kwargs)
