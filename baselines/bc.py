"""Behaviour cloning: fit an SB3 ``ActorCriticPolicy`` to expert actions by maximum likelihood.

The loss is the negative log-likelihood of the expert's normalised action under the policy's
Gaussian (as SB3's ``policy.evaluate_actions`` computes it), so the result is an ordinary SB3
actor-critic that PPO can continue from. Episodes, not rows, are split into training and
validation sets (rows of one episode are strongly correlated); training stops when the
validation NLL has not improved for ``patience`` epochs and keeps the best epoch's weights.
"""

from __future__ import annotations

import contextlib
import copy
import dataclasses
from collections.abc import Iterator
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import torch
from numpy.typing import NDArray
from stable_baselines3.common.policies import ActorCriticPolicy
from tqdm import tqdm

from baselines.dataset import Demonstrations
from baselines.policy import (
    LearnedPolicy,
    ObservationScaler,
    PolicyArchitecture,
    action_gaussian,
    build_policy,
)
from baselines.scalars import summary_writer
from envs.validation import require_integers


@dataclass(frozen=True, kw_only=True)
class BCConfig:
    """Behaviour-cloning settings."""

    epochs: int = 100
    """Most passes over the training rows."""
    batch_size: int = 256
    """Rows (agent-steps) per gradient step."""
    learning_rate: float = 1e-3
    """Adam step size."""
    validation_fraction: float = 0.2
    """Share of the episodes held out for validation (at least one episode each way)."""
    patience: int = 10
    """Stop after this many epochs without a lower validation NLL."""
    seed: int = 0
    """Seeds the initial weights, the validation split and the batch order."""
    architecture: PolicyArchitecture = field(default_factory=PolicyArchitecture)
    """Network shape (ignored when continuing from a policy, which keeps its own)."""

    def __post_init__(self) -> None:
        require_integers(self, ("epochs", "batch_size", "patience"), 1)
        if not (np.isfinite(self.learning_rate) and self.learning_rate > 0):
            raise ValueError(f"BCConfig.learning_rate must be positive, got {self.learning_rate!r}")
        if not 0.0 < self.validation_fraction < 1.0:
            raise ValueError(
                f"BCConfig.validation_fraction must lie in (0, 1), got {self.validation_fraction!r}"
            )


@dataclass(frozen=True)
class EpochStats:
    """One epoch of training."""

    epoch: int
    train_nll: float
    """Mean negative log-likelihood of the expert actions over the training rows (nats)."""
    validation_nll: float
    """The same on the validation rows, after the epoch (nats)."""
    validation_action_mse: float
    """Mean squared error of the deterministic action on the validation rows (normalised
    action units squared)."""


@dataclass(frozen=True)
class BCResult:
    """A trained policy and how training went."""

    policy: LearnedPolicy
    history: tuple[EpochStats, ...]
    best_epoch: int
    """Epoch whose weights were kept (the lowest validation NLL)."""
    stopped_early: bool
    train_episodes: int
    validation_episodes: int

    @property
    def best(self) -> EpochStats:
        return self.history[self.best_epoch]

    def summary(self) -> dict[str, Any]:
        """Plain JSON values (also the checkpoint's metadata)."""
        return {
            "epochs_run": len(self.history),
            "best_epoch": self.best_epoch,
            "stopped_early": self.stopped_early,
            "train_episodes": self.train_episodes,
            "validation_episodes": self.validation_episodes,
            "train_nll": self.best.train_nll,
            "validation_nll": self.best.validation_nll,
            "validation_action_mse": self.best.validation_action_mse,
        }


def split_episodes(
    episode: NDArray[np.int64], validation_fraction: float, seed: int
) -> NDArray[np.bool_]:
    """Validation mask over rows: whole episodes, at least one held out and one kept.

    Each episode's draw depends only on ``(seed, episode id)``, so an episode stays on its side
    when a data set grows (DAgger), and validation rows never become training rows.

    Raises:
        ValueError: fewer than two episodes.
    """
    ids = np.unique(episode)
    if len(ids) < 2:
        raise ValueError(
            f"a validation split by episode needs at least 2 episodes, the data has {len(ids)}"
        )
    draws = np.array([np.random.default_rng([seed, int(i)]).random() for i in ids])
    held_out = draws < validation_fraction
    if not held_out.any():
        held_out[np.argmin(draws)] = True
    if held_out.all():
        held_out[np.argmax(draws)] = False
    return np.isin(episode, ids[held_out])


def train_bc(
    demos: Demonstrations,
    config: BCConfig,
    *,
    init_from: LearnedPolicy | None = None,
    tensorboard_dir: Path | None = None,
    progress: bool = False,
) -> BCResult:
    """Fit a policy to ``demos`` by behaviour cloning.

    Args:
        demos: expert-labelled rows (at least two episodes).
        config: training settings.
        init_from: continue from this policy's weights and observation statistics (DAgger's
            warm start); otherwise a fresh network whose statistics are fitted to the training
            observations.
        tensorboard_dir: write TensorBoard scalars here (``ValueError`` when TensorBoard is
            not installed).
        progress: show a progress bar over epochs.

    Returns:
        The best epoch's policy, as a :class:`LearnedPolicy`, and the training history.
    """
    validation = split_episodes(demos.episode, config.validation_fraction, config.seed)
    layout = demos.layout
    if init_from is not None:
        demos.check_layout(init_from.layout)
    observations = torch.as_tensor(demos.observations)
    actions = torch.as_tensor(demos.actions)
    train_rows = torch.as_tensor(np.flatnonzero(~validation))
    validation_rows = torch.as_tensor(np.flatnonzero(validation))
    with _single_thread(), summary_writer(tensorboard_dir) as writer:
        torch.manual_seed(config.seed)
        if init_from is None:
            architecture = config.architecture
            policy = build_policy(layout, architecture, config.learning_rate)
            scaler = policy.features_extractor
            assert isinstance(scaler, ObservationScaler)
            scaler.fit(demos.observations[~validation])
        else:
            architecture = init_from.architecture
            policy = copy.deepcopy(init_from.policy)
        optimiser = torch.optim.Adam(policy.parameters(), lr=config.learning_rate)
        generator = torch.Generator().manual_seed(config.seed)
        history: list[EpochStats] = []
        best_state, best_epoch, best_nll, stale = policy.state_dict(), 0, np.inf, 0
        epochs = tqdm(range(config.epochs), desc="behaviour cloning", disable=not progress)
        for epoch in epochs:
            policy.set_training_mode(True)
            order = train_rows[torch.randperm(len(train_rows), generator=generator)]
            total = 0.0
            for start in range(0, len(order), config.batch_size):
                rows = order[start : start + config.batch_size]
                loss = _nll(action_gaussian(policy, observations[rows]), actions[rows])
                optimiser.zero_grad()
                loss.backward()
                optimiser.step()
                total += loss.item() * len(rows)
            policy.set_training_mode(False)
            stats = EpochStats(
                epoch,
                total / len(order),
                *_validation_scores(
                    policy, observations[validation_rows], actions[validation_rows]
                ),
            )
            history.append(stats)
            if writer is not None:
                for name, value in dataclasses.asdict(stats).items():
                    if name != "epoch":
                        writer.add_scalar(f"bc/{name}", value, epoch)
            epochs.set_postfix(train_nll=stats.train_nll, validation_nll=stats.validation_nll)
            if stats.validation_nll < best_nll:
                best_state, best_epoch, best_nll = (
                    copy.deepcopy(policy.state_dict()),
                    epoch,
                    stats.validation_nll,
                )
                stale = 0
            else:
                stale += 1
                if stale >= config.patience:
                    break
        policy.load_state_dict(best_state)
    result = BCResult(
        policy=LearnedPolicy(policy, layout, architecture),
        history=tuple(history),
        best_epoch=best_epoch,
        stopped_early=len(history) < config.epochs,
        train_episodes=len(np.unique(demos.episode[~validation])),
        validation_episodes=len(np.unique(demos.episode[validation])),
    )
    result.policy.metadata.update(
        {
            **result.summary(),
            "samples": len(demos),
            "scenarios": sorted(set(demos.scenario.tolist())),
            # Reset seeds of every episode trained on, so evaluations can refuse to reuse them
            # (DAgger's students are trained on the aggregate, so this covers them too).
            "training_seeds": np.unique(demos.seed).astype(int).tolist(),
            "config": dataclasses.asdict(config),
        }
    )
    return result


def _validation_scores(
    policy: ActorCriticPolicy, observations: torch.Tensor, actions: torch.Tensor
) -> tuple[float, float]:
    """Validation NLL and the squared error of the deterministic (mean, clipped) action."""
    with torch.no_grad():
        gaussian = action_gaussian(policy, observations)
        nll = _nll(gaussian, actions)
        mean = gaussian.mean.clamp(-1.0, 1.0)
        return float(nll), float(((mean - actions) ** 2).mean())


def _nll(gaussian: torch.distributions.Normal, actions: torch.Tensor) -> torch.Tensor:
    """Mean NLL of ``actions`` (what SB3's ``evaluate_actions`` gives, without running the
    value network, which behaviour cloning does not train)."""
    return -gaussian.log_prob(actions).sum(dim=1).mean()


@contextlib.contextmanager
def _single_thread() -> Iterator[None]:
    """One torch thread while training: reproducible sums, and fair on a shared machine."""
    previous = torch.get_num_threads()
    torch.set_num_threads(1)
    try:
        yield
    finally:
        torch.set_num_threads(previous)
