"""PPO with parameter sharing (one policy for every robot), optionally started from BC or DAgger.

The team runs as an SB3 ``VecEnv``, every robot a row: by default the batched env
(:func:`envs.vector.make_batched_sb3_vec_env`, all worlds stepped in compiled loops), else
SuperSuit's chain (:func:`envs.vector.make_sb3_vec_env`). Both give the same rows, so the same
seed trains the same weights through either; ``PPOConfig.vec_env`` chooses, and
:func:`chosen_vec_env` says which ``auto`` takes.

The policy is built like the imitation students (:class:`baselines.policy.PolicyArchitecture`
with the :class:`~baselines.policy.ObservationScaler` features extractor), so ``init_from``
copies a BC or DAgger ``state_dict`` into it unchanged, observation statistics included.

A trained model is saved as a student in this project's weights-only ``.pt`` checkpoint
(:func:`ppo_student`, then :meth:`~baselines.policy.LearnedPolicy.save`), which loads without
unpickling anything. SB3's own ``.zip`` (``model.save``) keeps the optimiser and can resume
training; it carries one extra attribute, ``observation_layout``
(:meth:`~envs.layout.ObservationLayout.describe`: version, sizes, field names and shapes; older
models hold only the sizes and are read as layout version 1), checked by :func:`load_ppo`. SB3
unpickles parts of a ``.zip`` when loading it, so :func:`baselines.load_policy` refuses one
unless told to trust it.
"""

from __future__ import annotations

import zipfile
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Literal

import numpy as np
import torch
from stable_baselines3 import PPO
from stable_baselines3.common.callbacks import BaseCallback
from tqdm import tqdm

from baselines.policy import ACTIVATIONS, LearnedPolicy, PolicyArchitecture, check_trained_layout
from baselines.scalars import check_tensorboard
from envs import EnvConfig, ObservationLayout, Scenario
from envs.physics import compiled_chipmunk_supported
from envs.validation import require_integers
from envs.vector import make_batched_sb3_vec_env, make_sb3_vec_env

VecEnvKind = Literal["auto", "batched", "supersuit"]


@dataclass(frozen=True, kw_only=True)
class PPOConfig:
    """PPO settings (SB3's names; a timestep is one robot-step)."""

    timesteps: int = 200_000
    """Robot-steps to train for (every robot of every environment counts)."""
    num_envs: int = 4
    """Copies of the team stepped together."""
    n_steps: int = 256
    """Steps per robot row between updates."""
    batch_size: int = 256
    """Minibatch size (robot-steps)."""
    n_epochs: int = 10
    """Passes over each rollout."""
    learning_rate: float = 3e-4
    """Adam step size."""
    gamma: float = 0.99
    """Discount per control period."""
    seed: int = 0
    """Seeds the networks, the environments and the action noise."""
    architecture: PolicyArchitecture = field(default_factory=PolicyArchitecture)
    """Network shape (ignored with ``init_from``, which brings its own)."""
    value_warmup_timesteps: int = 0
    """Robot-steps, counted within ``timesteps``, during which only the value network learns
    (the policy and its log std frozen). A policy from BC or DAgger arrives with an untrained
    critic, whose advantages would otherwise push the policy about at random at first."""
    vec_env: VecEnvKind = "auto"
    """``batched`` (:class:`envs.vector.BatchedSB3VecEnv`), ``supersuit``, or ``auto``: the
    batched env wherever it runs (it is the faster, README "Many worlds at once"), SuperSuit
    where it cannot (a platform whose C ABI the compiled physics loop does not support, or
    ``RewardConfig.terminate_on_contact``)."""

    def __post_init__(self) -> None:
        if self.vec_env not in ("auto", "batched", "supersuit"):
            raise ValueError(
                f"PPOConfig.vec_env must be 'auto', 'batched' or 'supersuit', got {self.vec_env!r}"
            )
        if (
            not isinstance(self.value_warmup_timesteps, int)
            or not 0 <= self.value_warmup_timesteps < self.timesteps
        ):
            raise ValueError(
                "PPOConfig.value_warmup_timesteps must be an integer in [0, timesteps), got "
                f"{self.value_warmup_timesteps!r}"
            )
        require_integers(self, ("timesteps", "num_envs", "n_steps", "batch_size", "n_epochs"), 1)
        if not (np.isfinite(self.learning_rate) and self.learning_rate > 0):
            raise ValueError(
                f"PPOConfig.learning_rate must be positive, got {self.learning_rate!r}"
            )
        if not 0.0 < self.gamma <= 1.0:
            raise ValueError(f"PPOConfig.gamma must lie in (0, 1], got {self.gamma!r}")


class _TqdmCallback(BaseCallback):
    """A tqdm bar over timesteps (SB3's own bar needs ``rich``)."""

    def __init__(self, total: int) -> None:
        super().__init__()
        self._bar = tqdm(total=total, desc="ppo", unit="step")

    def _on_step(self) -> bool:
        self._bar.update(self.training_env.num_envs)
        return True

    def close(self) -> None:
        self._bar.close()


def make_ppo(
    scenario: Scenario,
    env_config: EnvConfig,
    config: PPOConfig,
    *,
    init_from: LearnedPolicy | None = None,
    tensorboard_dir: Path | None = None,
) -> PPO:
    """An untrained PPO model on ``scenario``, its policy copied from ``init_from`` if given.

    Args:
        scenario: the scenario to train on.
        env_config: environment configuration.
        config: PPO settings.
        init_from: a BC or DAgger student whose weights (policy, value net, log std and
            observation statistics) PPO starts from; its architecture replaces
            ``config.architecture``.
        tensorboard_dir: SB3's ``tensorboard_log`` (``ValueError`` when TensorBoard is missing).

    Raises:
        ValueError: ``init_from`` was trained for another observation layout.
    """
    layout = ObservationLayout(env_config.max_team_size, env_config.max_obstacles_observed)
    architecture = config.architecture
    if init_from is not None:
        if (init_from.layout.max_team_size, init_from.layout.max_obstacles) != (
            layout.max_team_size,
            layout.max_obstacles,
        ):
            raise ValueError(
                f"init_from was trained for observation size {init_from.layout.size}, the "
                f"environment's is {layout.size}"
            )
        architecture = init_from.architecture
    kind = chosen_vec_env(env_config, config)
    make_vec_env = make_batched_sb3_vec_env if kind == "batched" else make_sb3_vec_env
    model = PPO(
        "MlpPolicy",
        make_vec_env(scenario, config.num_envs, env_config),
        learning_rate=config.learning_rate,
        n_steps=config.n_steps,
        batch_size=config.batch_size,
        n_epochs=config.n_epochs,
        gamma=config.gamma,
        policy_kwargs=architecture.policy_kwargs(),
        tensorboard_log=_tensorboard_log(tensorboard_dir),
        seed=config.seed,
        device="cpu",
        verbose=0,
    )
    if init_from is not None:
        model.policy.load_state_dict(init_from.policy.state_dict())
    # Saved with the model (SB3 keeps the model's attributes) and checked by load_ppo.
    model.observation_layout = layout.describe()  # type: ignore[attr-defined]
    return model


def chosen_vec_env(env_config: EnvConfig, config: PPOConfig) -> Literal["batched", "supersuit"]:
    """The vector env :func:`make_ppo` uses for ``config.vec_env``."""
    if config.vec_env != "auto":
        return config.vec_env
    if compiled_chipmunk_supported() and not env_config.reward.terminate_on_contact:
        return "batched"
    return "supersuit"


def train_ppo(
    scenario: Scenario,
    env_config: EnvConfig,
    config: PPOConfig,
    *,
    init_from: LearnedPolicy | None = None,
    tensorboard_dir: Path | None = None,
    progress: bool = False,
) -> PPO:
    """Train PPO on ``scenario`` for ``config.timesteps`` (arguments as :func:`make_ppo`).

    Args:
        scenario: the scenario to train on.
        env_config: environment configuration.
        config: PPO settings.
        init_from: a BC or DAgger student to start from.
        tensorboard_dir: SB3's ``tensorboard_log``.
        progress: show a progress bar.
    """
    model = make_ppo(
        scenario, env_config, config, init_from=init_from, tensorboard_dir=tensorboard_dir
    )
    venv = model.get_env()
    callback = _TqdmCallback(config.timesteps) if progress else None
    warmup = config.value_warmup_timesteps
    if warmup:
        actor = policy_parameters(model)
        for parameter in actor:
            parameter.requires_grad_(False)  # no gradient: Adam leaves them as they are
        model.learn(total_timesteps=warmup, callback=callback)
        for parameter in actor:
            parameter.requires_grad_(True)
    model.learn(
        total_timesteps=config.timesteps - warmup,
        callback=callback,
        reset_num_timesteps=not warmup,
    )
    if callback is not None:
        callback.close()
    if venv is not None:
        venv.close()
    return model


def policy_parameters(model: PPO) -> list[torch.nn.Parameter]:
    """The actor's parameters: policy MLP, action layer and log std (the features extractor,
    an :class:`~baselines.policy.ObservationScaler`, has none)."""
    policy = model.policy
    return [
        *policy.mlp_extractor.policy_net.parameters(),
        *policy.action_net.parameters(),
        policy.log_std,
    ]


def _tensorboard_log(directory: Path | None) -> str | None:
    check_tensorboard(directory, "tensorboard_dir")
    return None if directory is None else str(directory)


def load_ppo(path: Path, layout: ObservationLayout | None = None) -> LearnedPolicy:
    """The policy of an SB3 PPO ``.zip`` saved from :func:`train_ppo`, as a :class:`LearnedPolicy`.

    Raises:
        FileNotFoundError: no such file.
        ValueError: an unreadable file, one without ``observation_layout``, or one trained for
            another layout than ``layout``.
    """
    path = Path(path)
    if not path.is_file():
        raise FileNotFoundError(f"no PPO model at {path}")
    # SB3 asserts that the archive holds its data entry, so an AssertionError is a bad file too.
    try:
        model = PPO.load(path, device="cpu")
    except (
        zipfile.BadZipFile,
        AssertionError,
        ValueError,
        KeyError,
        RuntimeError,
        EOFError,
        OSError,
    ) as error:
        raise ValueError(
            f"{path}: not a readable SB3 PPO model (truncated or corrupt?): {error}"
        ) from error
    recorded: dict[str, Any] | None = getattr(model, "observation_layout", None)
    if not isinstance(recorded, dict):
        raise ValueError(f"{path}: no observation_layout: not saved by baselines.ppo.train_ppo")
    try:
        mine = ObservationLayout.from_description(recorded)
        if layout is not None:
            check_trained_layout(mine, layout)
    except ValueError as error:
        raise ValueError(f"{path}: {error}") from error
    try:
        return ppo_student(model, mine)
    except ValueError as error:
        raise ValueError(f"{path}: {error}") from error


def ppo_student(model: PPO, layout: ObservationLayout) -> LearnedPolicy:
    """The policy of a PPO model from :func:`make_ppo` as a :class:`LearnedPolicy` (sharing its
    parameters), which :meth:`~LearnedPolicy.save` writes as a weights-only ``.pt``.

    Raises:
        ValueError: a network that :func:`make_ppo` did not build.
    """
    policy = model.policy
    activation = {cls: name for name, cls in ACTIVATIONS.items()}.get(policy.activation_fn)
    net_arch = policy.net_arch
    if activation is None or not isinstance(net_arch, dict) or net_arch["pi"] != net_arch["vf"]:
        raise ValueError("the network was not built by baselines.ppo.make_ppo")
    architecture = PolicyArchitecture(
        hidden_sizes=tuple(net_arch["pi"]),
        activation=activation,  # type: ignore[arg-type]
        log_std_init=policy.log_std_init,
    )
    policy.set_training_mode(False)
    return LearnedPolicy(
        policy, layout, architecture, {"kind": "ppo", "timesteps": model.num_timesteps}
    )
