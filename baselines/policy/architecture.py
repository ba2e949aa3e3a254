"""The students' network: an SB3 ``ActorCriticPolicy`` built for the environment's spaces.

BC and DAgger train a Stable-Baselines3 ``ActorCriticPolicy`` built with the environment's own
spaces, so PPO can start from it (same ``net_arch``, same features extractor). Observations are
standardised inside the policy by :class:`ObservationScaler`, whose statistics are buffers of the
``state_dict``: a checkpoint carries them, and so does a PPO model started from it.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any, Literal

import numpy as np
import torch
from gymnasium import spaces
from numpy.typing import NDArray
from stable_baselines3.common.policies import ActorCriticPolicy
from stable_baselines3.common.torch_layers import BaseFeaturesExtractor
from torch import nn
from torch.distributions import Normal

from controllers.protocol import ACTION_SIZE
from envs.layout import ObservationLayout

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
