"""Parameter sharing for Stable-Baselines3: the team as one SB3 ``VecEnv`` through SuperSuit.

SuperSuit's ``pettingzoo_env_to_vec_env_v1`` turns the N robots of a ParallelEnv into N rows of a
vector env, so one SB3 policy drives every robot (parameter sharing); ``concat_vec_envs_v1``
stacks several copies. Two gaps between SuperSuit 3.11 and SB3 2.x are closed here:

- SB3 calls ``env.seed(seed)`` when an algorithm is given a seed, which SuperSuit's
  ``ConcatVecEnv`` lacks: the seed is kept and passed to the next ``reset``.
- Timeouts: the env marks a truncation with ``infos["TimeLimit.truncated"]``, SuperSuit adds the
  ``terminal_observation``, so SB3 bootstraps timeouts instead of treating them as terminal.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import numpy as np
import supersuit as ss
from supersuit.vector.sb3_vector_wrapper import SB3VecEnvWrapper

from envs.config import EnvConfig
from envs.env import TargetTrackingEnv
from envs.scenario import Scenario


class SeededSB3VecEnv(SB3VecEnvWrapper):
    """SuperSuit's SB3 wrapper with SB3's ``seed`` then ``reset`` protocol."""

    def __init__(self, venv: Any) -> None:
        super().__init__(venv)
        self._next_seed: int | None = None

    def seed(self, seed: int | None = None) -> Sequence[int | None]:  # type: ignore[override]
        self._next_seed = seed
        return [None if seed is None else seed + i for i in range(self.num_envs)]

    def reset(self, seed: int | None = None, options: dict[str, Any] | None = None) -> np.ndarray:
        seed = self._next_seed if seed is None else seed
        self._next_seed = None
        observations, self.reset_infos = self.venv.reset(seed=seed, options=options)
        return observations


def make_sb3_vec_env(
    scenario: str | Scenario = "paper_wall",
    num_envs: int = 1,
    config: EnvConfig | None = None,
) -> SeededSB3VecEnv:
    """``num_envs`` copies of the team, every robot a row, as one SB3 ``VecEnv``.

    Args:
        scenario: registered name or Scenario.
        num_envs: copies of the environment (each with ``scenario.n_robots`` rows).
        config: environment configuration.
    """
    if num_envs < 1:
        raise ValueError(f"num_envs must be at least 1, got {num_envs}")
    parallel = TargetTrackingEnv(scenario=scenario, config=config)
    vec = ss.pettingzoo_env_to_vec_env_v1(parallel)
    concatenated = ss.concat_vec_envs_v1(vec, num_envs, num_cpus=0, base_class="gymnasium")
    return SeededSB3VecEnv(concatenated)
