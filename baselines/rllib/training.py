"""Multi-agent PPO with RLlib (Ray's new API stack) on the ParallelEnv, writing a checkpoint
directory with this project's metadata (:mod:`baselines.rllib`)."""

from __future__ import annotations

import dataclasses
import json
import math
import os
import shutil
import time
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any, Literal

import numpy as np
import torch
from tqdm import tqdm

from baselines.rllib.checkpoint import (
    POLICY_MODES,
    RLLIB_FORMAT_VERSION,
    RLLIB_METADATA_FILE,
    SHARED_MODULE_ID,
)
from baselines.rllib.policy import _require_rllib
from envs import EnvConfig, Scenario, target_tracking_v3

if TYPE_CHECKING:
    from ray.rllib.env.wrappers.pettingzoo_env import ParallelPettingZooEnv

ENV_NAME = "nmpfc_target_tracking_v3"
"""Name under which the environment is registered with ``ray.tune.registry.register_env``."""


@dataclass(frozen=True, kw_only=True)
class RLlibPPOConfig:
    """RLlib PPO settings (a robot-step is one robot's step; an env step moves every robot)."""

    iterations: int = 50
    """Training iterations (``Algorithm.train()`` calls): one batch of experience and its
    PPO update each."""
    policies: Literal["shared", "per_robot"] = "shared"
    """``shared``: one RLModule for every robot (parameter sharing); ``per_robot``: one
    RLModule per robot."""
    train_batch_size: int = 4000
    """Env steps sampled per iteration (RLlib's ``train_batch_size_per_learner``)."""
    minibatch_size: int = 256
    """Robot-steps per module in each minibatch."""
    num_epochs: int = 10
    """Passes over each iteration's batch."""
    lr: float = 3e-4
    """Adam step size."""
    gamma: float = 0.99
    """Discount per control period."""
    gae_lambda: float = 0.95
    """GAE lambda."""
    clip_range: float = 0.2
    """PPO's clip of the probability ratio."""
    max_grad_norm: float = 0.5
    """Gradients are clipped to this global norm."""
    hidden_sizes: tuple[int, ...] = (64, 64)
    """Hidden layer widths of the policy network and, separately, of the value network."""
    activation: Literal["tanh", "relu"] = "tanh"
    """Hidden layer activation."""
    seed: int = 0
    """Seeds the networks, the action noise and the environments (env runner k: seed + k)."""
    num_env_runners: int = 0
    """Ray actors sampling in parallel; 0 samples in the driver process."""
    torch_threads: int = 1
    """Torch threads of this process while it trains (the learner, and the sampler when
    ``num_env_runners`` is 0); restored afterwards. One is the fastest for these small networks,
    and many times faster than two when other processes load the cores."""

    def __post_init__(self) -> None:
        for name in (
            "iterations",
            "train_batch_size",
            "minibatch_size",
            "num_epochs",
            "torch_threads",
        ):
            value = getattr(self, name)
            if not _is_int(value) or value < 1:
                raise ValueError(f"RLlibPPOConfig.{name} must be at least 1, got {value!r}")
        if not _is_int(self.num_env_runners) or self.num_env_runners < 0:
            raise ValueError(
                f"RLlibPPOConfig.num_env_runners must be at least 0, got {self.num_env_runners!r}"
            )
        if not _is_int(self.seed):
            raise ValueError(f"RLlibPPOConfig.seed must be an integer, got {self.seed!r}")
        if self.minibatch_size > self.train_batch_size:
            raise ValueError(
                f"RLlibPPOConfig.minibatch_size ({self.minibatch_size}) must not exceed "
                f"train_batch_size ({self.train_batch_size})"
            )
        if self.policies not in POLICY_MODES:
            raise ValueError(
                f"RLlibPPOConfig.policies must be one of {POLICY_MODES}, got {self.policies!r}"
            )
        if self.activation not in ("tanh", "relu"):
            raise ValueError(
                f"RLlibPPOConfig.activation must be 'tanh' or 'relu', got {self.activation!r}"
            )
        if not self.hidden_sizes or not all(_is_int(w) and w >= 1 for w in self.hidden_sizes):
            raise ValueError(
                "RLlibPPOConfig.hidden_sizes must be one or more positive integers, got "
                f"{self.hidden_sizes!r}"
            )
        for name in ("lr", "clip_range", "max_grad_norm"):
            value = getattr(self, name)
            if not (math.isfinite(value) and value > 0):
                raise ValueError(f"RLlibPPOConfig.{name} must be positive, got {value!r}")
        if not 0.0 < self.gamma <= 1.0:
            raise ValueError(f"RLlibPPOConfig.gamma must lie in (0, 1], got {self.gamma!r}")
        if not 0.0 <= self.gae_lambda <= 1.0:
            raise ValueError(
                f"RLlibPPOConfig.gae_lambda must lie in [0, 1], got {self.gae_lambda!r}"
            )


def _is_int(value: Any) -> bool:
    return isinstance(value, int) and not isinstance(value, bool)


def make_rllib_env(env_config: dict[str, Any]) -> ParallelPettingZooEnv:
    """The env creator registered as :data:`ENV_NAME`: the ParallelEnv in RLlib's wrapper.

    Args:
        env_config: RLlib's ``env_config`` with entries ``scenario`` (a :class:`envs.Scenario`)
            and ``config`` (an :class:`envs.EnvConfig`).
    """
    from ray.rllib.env.wrappers.pettingzoo_env import ParallelPettingZooEnv

    return ParallelPettingZooEnv(
        target_tracking_v3.parallel_env(
            scenario=env_config["scenario"], config=env_config["config"]
        )
    )


def _shared_module(agent_id: str, episode: Any, **kwargs: Any) -> str:
    """RLlib's policy mapping of ``policies="shared"``: every robot to one module."""
    return SHARED_MODULE_ID


def _own_module(agent_id: str, episode: Any, **kwargs: Any) -> str:
    """RLlib's policy mapping of ``policies="per_robot"``: each robot to its own module."""
    return agent_id


def agent_to_module(agents: list[str], policies: str) -> dict[str, str]:
    """The module id of each agent for a ``policies`` mode (``shared`` or ``per_robot``)."""
    mapping = _shared_module if policies == "shared" else _own_module
    return {agent: mapping(agent, None) for agent in agents}


def build_rllib_ppo(scenario: Scenario, env_config: EnvConfig, config: RLlibPPOConfig) -> Any:
    """RLlib's ``PPOConfig`` for multi-agent PPO on ``scenario`` (not yet built).

    Registers the environment as :data:`ENV_NAME`. Call ``.build_algo()`` on the result once
    Ray is initialised.

    Args:
        scenario: the scenario to train on.
        env_config: environment configuration.
        config: the PPO settings.
    """
    _require_rllib()
    from ray.rllib.algorithms.ppo import PPOConfig
    from ray.rllib.core.rl_module.default_model_config import DefaultModelConfig
    from ray.rllib.core.rl_module.multi_rl_module import MultiRLModuleSpec
    from ray.rllib.core.rl_module.rl_module import RLModuleSpec
    from ray.tune.registry import register_env

    register_env(ENV_NAME, make_rllib_env)
    agents = target_tracking_v3.parallel_env(scenario=scenario, config=env_config).possible_agents
    module_ids = sorted(set(agent_to_module(agents, config.policies).values()))
    return (
        PPOConfig()
        .environment(ENV_NAME, env_config={"scenario": scenario, "config": env_config})
        .env_runners(num_env_runners=config.num_env_runners, num_envs_per_env_runner=1)
        .learners(num_learners=0)
        .training(
            train_batch_size_per_learner=config.train_batch_size,
            minibatch_size=config.minibatch_size,
            num_epochs=config.num_epochs,
            lr=config.lr,
            gamma=config.gamma,
            lambda_=config.gae_lambda,
            clip_param=config.clip_range,
            grad_clip=config.max_grad_norm,
            grad_clip_by="global_norm",
            use_kl_loss=False,
            # RLlib clips the squared value error at 10 by default, which zeroes the value
            # gradient for returns of hundreds; SB3 does not clip it.
            vf_clip_param=float("inf"),
        )
        .multi_agent(
            policies=set(module_ids),
            policy_mapping_fn=_shared_module if config.policies == "shared" else _own_module,
        )
        .rl_module(
            model_config=DefaultModelConfig(
                fcnet_hiddens=list(config.hidden_sizes),
                fcnet_activation=config.activation,
                vf_share_layers=False,
                free_log_std=True,
            ),
            rl_module_spec=MultiRLModuleSpec(
                rl_module_specs={module_id: RLModuleSpec() for module_id in module_ids}
            ),
        )
        .debugging(seed=config.seed)
    )


def train_rllib_ppo(
    scenario: Scenario,
    env_config: EnvConfig,
    config: RLlibPPOConfig,
    out: Path,
    *,
    progress: bool = False,
) -> dict[str, Any]:
    """Train multi-agent PPO with RLlib and write its checkpoint directory to ``out``.

    Ray is initialised (``num_cpus=max(1, num_env_runners)``, no dashboard) and shut down
    again unless it is already running. The checkpoint is written beside ``out`` and renamed
    into place; an earlier checkpoint of this module at ``out`` is replaced.

    Reproducibility: with ``num_env_runners`` 0 or 1, two runs with one seed and one config
    give the same weights and returns bit for bit on one machine and set of library versions.
    RLlib seeds the process's global ``random``, numpy and torch generators; it also switches
    on ``torch.use_deterministic_algorithms``, which is switched back afterwards, as is the
    number of torch threads.

    Args:
        scenario: the scenario to train on.
        env_config: environment configuration.
        config: the PPO settings.
        out: checkpoint directory to write.
        progress: show a progress bar over iterations with the latest return.

    Returns:
        ``out``, ``policies``, ``modules``, ``iterations``, ``env_steps``, ``timesteps``
        (robot-steps), ``episode_return_mean`` (per iteration: RLlib's mean team return, the
        sum over robots, of the episodes that ended during the iteration, at most the last 100;
        None when none ended) and ``seconds``.

    Raises:
        ImportError: Ray or RLlib is not installed.
        FileExistsError: ``out`` exists and is neither empty nor a checkpoint of this module.
    """
    _require_rllib()
    import ray
    from ray.rllib.utils.metrics import (
        ENV_RUNNER_RESULTS,
        EPISODE_RETURN_MEAN,
        NUM_AGENT_STEPS_SAMPLED_LIFETIME,
        NUM_ENV_STEPS_SAMPLED_LIFETIME,
    )

    start = time.perf_counter()
    out = Path(out)
    if out.exists() and not _replaceable(out):
        raise FileExistsError(
            f"{out} exists and is not an RLlib checkpoint written here: choose another out"
        )
    env = target_tracking_v3.parallel_env(scenario=scenario, config=env_config)
    mapping = agent_to_module(env.possible_agents, config.policies)
    algorithm_config = build_rllib_ppo(scenario, env_config, config)
    started_ray = not ray.is_initialized()
    if started_ray:
        ray.init(num_cpus=max(1, config.num_env_runners), include_dashboard=False)
    deterministic_algorithms = torch.are_deterministic_algorithms_enabled()
    threads = torch.get_num_threads()
    torch.set_num_threads(config.torch_threads)
    returns: list[float | None] = []
    env_steps = robot_steps = 0
    partial = out.with_name(f".{out.name}.partial")
    if partial.exists():  # left by an interrupted run
        shutil.rmtree(partial)
    try:
        algo = algorithm_config.build_algo()
        try:
            bar = tqdm(
                range(config.iterations), desc="rllib_ppo", unit="iter", disable=not progress
            )
            for _ in bar:
                result = algo.train()
                runners = result[ENV_RUNNER_RESULTS]
                value = runners.get(EPISODE_RETURN_MEAN)
                returns.append(None if value is None or not np.isfinite(value) else float(value))
                env_steps = int(result[NUM_ENV_STEPS_SAMPLED_LIFETIME])
                robot_steps = int(sum(runners.get(NUM_AGENT_STEPS_SAMPLED_LIFETIME, {}).values()))
                bar.set_postfix(return_mean=returns[-1])
            algo.save_to_path(partial.resolve())
        finally:
            algo.stop()
    finally:
        torch.use_deterministic_algorithms(deterministic_algorithms)
        torch.set_num_threads(threads)
        if started_ray:
            ray.shutdown()
    metadata = {
        "format_version": RLLIB_FORMAT_VERSION,
        "kind": "rllib_ppo",
        "scenario": scenario.name,
        "layout": env.layout.describe(),
        "policies": config.policies,
        "agent_to_module": mapping,
        "iterations": config.iterations,
        "episode_return_mean": returns,
        "env_steps": env_steps,
        "timesteps": robot_steps,
        "config": dataclasses.asdict(config),
        "ray_version": ray.__version__,
    }
    (partial / RLLIB_METADATA_FILE).write_text(json.dumps(metadata, indent=2) + "\n")
    if out.exists():
        shutil.rmtree(out)
    os.replace(partial, out)
    return {
        "out": str(out),
        "policies": config.policies,
        "modules": sorted(set(mapping.values())),
        "iterations": config.iterations,
        "env_steps": env_steps,
        "timesteps": robot_steps,
        "episode_return_mean": returns,
        "seconds": time.perf_counter() - start,
    }


def _replaceable(out: Path) -> bool:
    """Whether ``out`` may be overwritten: an empty directory or a checkpoint of this module."""
    return out.is_dir() and (not any(out.iterdir()) or (out / RLLIB_METADATA_FILE).is_file())
