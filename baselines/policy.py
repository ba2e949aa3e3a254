"""Learned policies: an SB3 ``ActorCriticPolicy`` as a :class:`controllers.Controller`.

BC and DAgger train a Stable-Baselines3 ``ActorCriticPolicy`` built with the environment's own
spaces, so PPO can start from it (same ``net_arch``, same features extractor). Observations are
standardised inside the policy by :class:`ObservationScaler`, whose statistics are buffers of the
``state_dict``: a checkpoint carries them, and so does a PPO model started from it.

A checkpoint (``.pt``, ``torch.save``; read back with ``torch.load(weights_only=True)``) is a
dict, format version 1:

=================  =================================================================
key                content
=================  =================================================================
format_version     1 (:data:`CHECKPOINT_VERSION`)
kind               what trained it: ``behaviour_cloning``, ``dagger`` or ``ppo``
state_dict         the ``ActorCriticPolicy`` state dict (CPU tensors)
state_dict_sha256  SHA-256 of the state dict's tensors, to detect corrupted bytes
layout             the observation layout (:meth:`ObservationLayout.describe`):
                   ``version``, ``max_team_size``, ``max_obstacles``, ``size`` and
                   ``fields`` (every field's name and shape, in order)
net_arch           ``{"pi": [...], "vf": [...]}`` hidden layer sizes
activation         ``tanh`` or ``relu``
metadata           training summary (plain JSON values)
=================  =================================================================

Checkpoints written before the layout's version and fields were recorded hold only its sizes;
they are read as layout version 1, whose fields are this library's.
"""

from __future__ import annotations

import hashlib
import json
import pickle
import zipfile
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Literal, Protocol

import numpy as np
import torch
from gymnasium import spaces
from numpy.typing import NDArray
from stable_baselines3.common.policies import ActorCriticPolicy
from stable_baselines3.common.torch_layers import BaseFeaturesExtractor
from torch import nn
from torch.distributions import Normal

from baselines.inference import MeanNetwork
from controllers.protocol import ACTION_SIZE, Policy
from envs.files import replace_atomically
from envs.layout import ObservationLayout

CHECKPOINT_VERSION = 1
"""Version of the checkpoint format this module writes and reads."""

ACTIVATIONS: dict[str, type[nn.Module]] = {"tanh": nn.Tanh, "relu": nn.ReLU}

SCALED_OBSERVATION_CLIP = 10.0
"""Standardised observations are clipped to this many standard deviations."""

MIN_SCALE = 1e-6
"""Observation entries whose spread is below this keep scale 1 (e.g. unused padding slots)."""


@dataclass(frozen=True, kw_only=True)
class PolicyArchitecture:
    """Shape of the actor-critic network (the policy and value networks are alike)."""

    hidden_sizes: tuple[int, ...] = (64, 64)
    """Hidden layer widths of both the policy and the value network (SB3's PPO default)."""
    activation: Literal["tanh", "relu"] = "tanh"
    """Hidden layer activation."""
    log_std_init: float = 0.0
    """Initial log standard deviation of the Gaussian action distribution (log of normalised
    action units)."""

    def __post_init__(self) -> None:
        if not self.hidden_sizes or not all(
            isinstance(width, int) and width >= 1 for width in self.hidden_sizes
        ):
            raise ValueError(
                "PolicyArchitecture.hidden_sizes must be one or more positive integers, got "
                f"{self.hidden_sizes!r}"
            )
        if self.activation not in ACTIVATIONS:
            raise ValueError(
                f"PolicyArchitecture.activation must be one of {sorted(ACTIVATIONS)}, "
                f"got {self.activation!r}"
            )
        if not np.isfinite(self.log_std_init):
            raise ValueError(
                f"PolicyArchitecture.log_std_init must be finite, got {self.log_std_init!r}"
            )

    @property
    def net_arch(self) -> dict[str, list[int]]:
        """SB3's ``net_arch``."""
        return {"pi": list(self.hidden_sizes), "vf": list(self.hidden_sizes)}

    def policy_kwargs(self) -> dict[str, Any]:
        """``policy_kwargs`` for SB3 (``PPO("MlpPolicy", env, policy_kwargs=...)``)."""
        return {
            "net_arch": self.net_arch,
            "activation_fn": ACTIVATIONS[self.activation],
            "log_std_init": self.log_std_init,
            "features_extractor_class": ObservationScaler,
        }


class ObservationScaler(BaseFeaturesExtractor):
    """Standardises flat observations with fixed statistics kept as ``state_dict`` buffers.

    The statistics start as the identity; :meth:`fit` sets them from training observations.
    """

    offset: torch.Tensor
    scale: torch.Tensor

    def __init__(self, observation_space: spaces.Box) -> None:
        size = int(np.prod(observation_space.shape))
        super().__init__(observation_space, features_dim=size)
        self.register_buffer("offset", torch.zeros(size))
        self.register_buffer("scale", torch.ones(size))

    def fit(self, observations: NDArray[np.floating]) -> None:
        """Set the statistics to the mean and standard deviation of ``observations``."""
        obs = np.asarray(observations, dtype=np.float64)
        spread = obs.std(axis=0)
        # Entries that never vary (padding, masks of absent slots) would divide by ~0.
        scale = np.where(spread > MIN_SCALE, spread, 1.0)
        self.offset.copy_(torch.as_tensor(obs.mean(axis=0), dtype=torch.float32))
        self.scale.copy_(torch.as_tensor(scale, dtype=torch.float32))

    def forward(self, observations: torch.Tensor) -> torch.Tensor:
        scaled = (observations.flatten(1) - self.offset) / self.scale
        return torch.clamp(scaled, -SCALED_OBSERVATION_CLIP, SCALED_OBSERVATION_CLIP)


def observation_space(layout: ObservationLayout) -> spaces.Box:
    """The environment's per-robot observation space for ``layout``."""
    return spaces.Box(-np.inf, np.inf, (layout.size,), np.float32)


ACTION_SPACE = spaces.Box(-1.0, 1.0, (ACTION_SIZE,), np.float32)
"""The environment's per-robot action space: the normalised command."""


def build_policy(
    layout: ObservationLayout, architecture: PolicyArchitecture, learning_rate: float = 3e-4
) -> ActorCriticPolicy:
    """A fresh ``ActorCriticPolicy`` for the environment's spaces (CPU, training mode off).

    Args:
        layout: observation layout of the environment.
        architecture: network shape.
        learning_rate: of the policy's own optimiser (used by PPO, not by BC).
    """
    policy = ActorCriticPolicy(
        observation_space(layout),
        ACTION_SPACE,
        lambda _: learning_rate,
        **architecture.policy_kwargs(),
    )
    policy.set_training_mode(False)
    return policy


def action_gaussian(policy: ActorCriticPolicy, observations: torch.Tensor) -> Normal:
    """The policy's Gaussian over normalised actions for ``observations`` ``(B, size)``."""
    distribution = policy.get_distribution(observations).distribution
    if not isinstance(distribution, Normal):
        raise TypeError(f"expected a Gaussian action distribution, got {type(distribution)}")
    return distribution


def check_trained_layout(trained: ObservationLayout, layout: ObservationLayout) -> None:
    """Raise ``ValueError`` when a policy ``trained`` for one observation layout is given
    another (``layout``, the environment's)."""
    if (trained.max_team_size, trained.max_obstacles) != (
        layout.max_team_size,
        layout.max_obstacles,
    ):
        raise ValueError(
            f"the policy was trained for observation size {trained.size} (max_team_size="
            f"{trained.max_team_size}, max_obstacles={trained.max_obstacles}) but the environment "
            f"has {layout.size} (max_team_size={layout.max_team_size}, max_obstacles="
            f"{layout.max_obstacles})"
        )


class EnvLike(Protocol):
    """What :func:`load_policy` reads from the environment."""

    layout: ObservationLayout


class LearnedPolicy(Policy):
    """An ``ActorCriticPolicy`` as a :class:`controllers.Controller` for one robot or a batch.

    Deterministic actions are the Gaussian mean; stochastic ones are drawn from the policy's
    Gaussian with the policy's own generator (seeded by :meth:`reset`). Both are clipped to
    ``[-1, 1]``. The mean is computed by one compiled kernel (:mod:`baselines.inference`), not
    by torch, so acting costs microseconds; training still goes through ``policy``.

    Args:
        policy: the network.
        layout: observation layout the network was built for.
        architecture: its shape (written to checkpoints).
        metadata: training summary (written to checkpoints; plain JSON values).
    """

    def __init__(
        self,
        policy: ActorCriticPolicy,
        layout: ObservationLayout,
        architecture: PolicyArchitecture,
        metadata: dict[str, Any] | None = None,
    ) -> None:
        if policy.observation_space.shape != (layout.size,):
            raise ValueError(
                f"the policy takes observations of shape {policy.observation_space.shape}, "
                f"the layout has size {layout.size}"
            )
        super().__init__(layout.size)
        self.policy = policy
        self.layout = layout
        self.architecture = architecture
        self.metadata = dict(metadata or {})
        self._generator = torch.Generator().manual_seed(0)
        # Views of the parameters: updates in place (training, load_state_dict) are seen.
        self._mean = MeanNetwork(policy, SCALED_OBSERVATION_CLIP)

    def reset(self, seed: int | None = None) -> None:
        """Reseed the generator of stochastic actions (when ``seed`` is given)."""
        if seed is not None:
            self._generator = torch.Generator().manual_seed(int(seed))

    def _predict_batch(
        self,
        observations: NDArray[np.floating],
        state: Any,
        episode_start: NDArray[np.bool_] | None,
        deterministic: bool,
    ) -> tuple[NDArray[np.float32], None]:
        """Not recurrent: ``state`` and ``episode_start`` are unused. A non-finite observation
        raises ``ValueError`` naming its row."""
        batch = np.ascontiguousarray(observations, dtype=np.float32)
        if deterministic:
            return self._mean(batch), None
        mean = torch.as_tensor(self._mean(batch, clip_actions=False))
        std = torch.exp(self.policy.log_std.detach()).expand_as(mean)
        noise = torch.randn(mean.shape, generator=self._generator)
        return (mean + std * noise).numpy(), None

    def save(self, path: Path, kind: str) -> None:
        """Write a checkpoint (the format of the module docstring).

        Args:
            path: destination ``.pt`` file.
            kind: what trained the policy, e.g. ``behaviour_cloning``.
        """
        state = {name: tensor.detach().cpu() for name, tensor in self.policy.state_dict().items()}
        checkpoint = {
            "format_version": CHECKPOINT_VERSION,
            "kind": kind,
            "state_dict": state,
            "state_dict_sha256": _state_digest(state),
            "layout": self.layout.describe(),
            "net_arch": self.architecture.net_arch,
            "activation": self.architecture.activation,
            # Through JSON so that only plain values reach the weights-only unpickler.
            "metadata": json.loads(json.dumps(self.metadata)),
        }
        replace_atomically(path, lambda temporary: torch.save(checkpoint, temporary))

    @classmethod
    def load(cls, path: Path, layout: ObservationLayout | None = None) -> LearnedPolicy:
        """Read a checkpoint written by :meth:`save`.

        Args:
            path: the ``.pt`` file.
            layout: if given, the observation layout the policy must have been built for.

        Raises:
            FileNotFoundError: no such file.
            ValueError: a truncated or corrupt file, another format version, a missing entry,
                weights that do not match the recorded network, or another observation layout.
        """
        path = Path(path)
        if not path.is_file():
            raise FileNotFoundError(f"no policy checkpoint at {path}")
        try:
            checkpoint = torch.load(path, map_location="cpu", weights_only=True)
        except (
            RuntimeError,
            EOFError,
            OSError,
            pickle.UnpicklingError,
            zipfile.BadZipFile,
        ) as error:
            first_line = (str(error).splitlines() or [type(error).__name__])[0]
            raise ValueError(
                f"{path}: not a readable policy checkpoint (truncated or corrupt?): {first_line}"
            ) from error
        try:
            return cls._from_checkpoint(checkpoint, layout)
        except (ValueError, TypeError, KeyError, AttributeError) as error:
            raise ValueError(f"{path}: {error}") from error

    @classmethod
    def _from_checkpoint(cls, checkpoint: Any, layout: ObservationLayout | None) -> LearnedPolicy:
        if not isinstance(checkpoint, dict) or "format_version" not in checkpoint:
            raise ValueError("no format_version entry: not a policy checkpoint")
        if checkpoint["format_version"] != CHECKPOINT_VERSION:
            raise ValueError(
                f"checkpoint format version {checkpoint['format_version']!r}; this library "
                f"reads version {CHECKPOINT_VERSION}"
            )
        missing = sorted(
            {"state_dict", "state_dict_sha256", "layout", "net_arch", "activation", "metadata"}
            - set(checkpoint)
        )
        if missing:
            raise ValueError(f"missing entries {missing}")
        mine = ObservationLayout.from_description(checkpoint["layout"])
        if layout is not None:
            check_trained_layout(mine, layout)
        state = checkpoint["state_dict"]
        if _state_digest(state) != checkpoint["state_dict_sha256"]:
            raise ValueError("the weights do not match their checksum: the file is corrupted")
        # A checksum only proves the bytes are the ones saved; NaN weights (a diverged run)
        # would otherwise fail later, blamed on the first robot's action.
        for name, tensor in state.items():
            if tensor.is_floating_point() and not bool(torch.isfinite(tensor).all()):
                raise ValueError(f"the weights {name!r} hold NaN or inf")
        net_arch = checkpoint["net_arch"]
        if net_arch["pi"] != net_arch["vf"]:
            raise ValueError(f"net_arch pi and vf differ: {net_arch}")
        architecture = PolicyArchitecture(
            hidden_sizes=tuple(net_arch["pi"]), activation=checkpoint["activation"]
        )
        policy = build_policy(mine, architecture)
        try:
            policy.load_state_dict(state)
        except RuntimeError as error:
            raise ValueError(f"the weights do not fit net_arch {net_arch}: {error}") from error
        metadata = {"kind": checkpoint.get("kind"), **checkpoint["metadata"]}
        return cls(policy, mine, architecture, metadata)


def _state_digest(state: dict[str, torch.Tensor]) -> str:
    """SHA-256 over the names, shapes, dtypes and bytes of a state dict's tensors."""
    digest = hashlib.sha256()
    for name in sorted(state):
        tensor = state[name].detach().cpu().contiguous()
        digest.update(f"{name}:{tuple(tensor.shape)}:{tensor.dtype};".encode())
        digest.update(tensor.numpy().tobytes())
    return digest.hexdigest()


PICKLE_REFUSAL = (
    "is a pickle, which runs arbitrary code when it is loaded. Load it only if you trust its "
    "origin, with trust_pickle=True (on the command line: --trust-pickle)"
)
"""Why a pickled policy format is refused by default (the end of the error message)."""
