"""A learned policy as a :class:`controllers.Controller`: the adapter round the network."""

from __future__ import annotations

from pathlib import Path
from typing import Any, Protocol

import numpy as np
import torch
from stable_baselines3.common.policies import ActorCriticPolicy

from baselines.inference import MeanNetwork
from baselines.policy.architecture import SCALED_OBSERVATION_CLIP, PolicyArchitecture
from baselines.policy.checkpoint import read_checkpoint, write_checkpoint
from controllers.protocol import Policy, PredictCall, Prediction
from envs.layout import ObservationLayout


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

    def _predict_batch(self, call: PredictCall) -> Prediction:
        """Not recurrent: ``state`` and ``episode_start`` are unused. A non-finite observation
        raises ``ValueError`` naming its row."""
        batch = np.ascontiguousarray(call.observations, dtype=np.float32)
        if call.deterministic:
            return self._mean(batch), None
        mean = torch.as_tensor(self._mean(batch, clip_actions=False))
        std = torch.exp(self.policy.log_std.detach()).expand_as(mean)
        noise = torch.randn(mean.shape, generator=self._generator)
        return (mean + std * noise).numpy(), None

    def save(self, path: Path, kind: str) -> None:
        """Write a checkpoint (:mod:`baselines.policy.checkpoint`).

        Args:
            path: destination ``.pt`` file.
            kind: what trained the policy, e.g. ``behaviour_cloning``.
        """
        write_checkpoint(path, self.policy, self.layout, self.architecture, kind, self.metadata)

    @classmethod
    def load(cls, path: Path, layout: ObservationLayout | None = None) -> LearnedPolicy:
        """Read a checkpoint written by :meth:`save` (:func:`read_checkpoint`, its errors).

        Args:
            path: the ``.pt`` file.
            layout: if given, the observation layout the policy must have been built for.
        """
        checkpoint = read_checkpoint(path, layout)
        return cls(
            checkpoint.network, checkpoint.layout, checkpoint.architecture, checkpoint.metadata
        )
