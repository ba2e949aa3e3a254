"""The one interface every policy satisfies, expert or learned, and two trivial policies.

:class:`Controller` mirrors Stable-Baselines3's ``predict`` so SB3's ``evaluate_policy`` and the
project's evaluator take any of them. An observation is one robot's flat observation ``(size,)``
or a batch ``(B, size)``; the action is the normalised action in ``[-1, 1]^3``, ``(3,)`` or
``(B, 3)``.
"""

from __future__ import annotations

from typing import Any, Protocol, runtime_checkable

import numpy as np
from numpy.typing import NDArray

ACTION_SIZE = 3
"""Normalised ``[v, vn, w]``."""


@runtime_checkable
class Controller(Protocol):
    """A policy for one robot (or a batch of robots, row by row)."""

    def reset(self, seed: int | None = None) -> None:
        """Start a new episode; ``seed`` reseeds a stochastic policy."""

    def predict(
        self,
        observation: NDArray[np.floating],
        state: Any = None,
        episode_start: NDArray[np.bool_] | None = None,
        deterministic: bool = True,
    ) -> tuple[NDArray[np.float32], Any]:
        """Action ``(3,)`` or ``(B, 3)`` for observation ``(size,)`` or ``(B, size)``, and state."""


def run_per_agent(
    controllers: dict[str, Controller], observations: dict[str, NDArray[np.floating]]
) -> dict[str, NDArray[np.float32]]:
    """One action per live agent of a ParallelEnv, each from that agent's own controller.

    Args:
        controllers: a controller per agent name (more agents than are live is fine).
        observations: the env's observations, keyed by live agent.

    Returns:
        Actions keyed like ``observations``, ready for ``env.step``.
    """
    missing = sorted(set(observations) - set(controllers))
    if missing:
        raise ValueError(f"no controller for agent(s) {missing}")
    return {
        agent: controllers[agent].predict(obs, deterministic=True)[0]
        for agent, obs in observations.items()
    }


def _action_shape(observation: NDArray[np.floating]) -> tuple[int, ...]:
    obs = np.asarray(observation)
    if obs.ndim not in (1, 2):
        raise ValueError(f"expected an observation (size,) or (B, size), got {obs.shape}")
    return (ACTION_SIZE,) if obs.ndim == 1 else (obs.shape[0], ACTION_SIZE)


class ZeroPolicy:
    """Always the zero normalised action: the stop command when the bounds are symmetric."""

    def reset(self, seed: int | None = None) -> None:
        del seed

    def predict(
        self,
        observation: NDArray[np.floating],
        state: Any = None,
        episode_start: NDArray[np.bool_] | None = None,
        deterministic: bool = True,
    ) -> tuple[NDArray[np.float32], None]:
        del state, episode_start, deterministic
        return np.zeros(_action_shape(observation), dtype=np.float32), None


class RandomPolicy:
    """Uniform random actions in ``[-1, 1]^3`` from its own seeded generator.

    Args:
        seed: seed of the generator; :meth:`reset` with a seed reseeds it.
    """

    def __init__(self, seed: int | None = None) -> None:
        self._rng = np.random.default_rng(seed)

    def reset(self, seed: int | None = None) -> None:
        if seed is not None:
            self._rng = np.random.default_rng(seed)

    def predict(
        self,
        observation: NDArray[np.floating],
        state: Any = None,
        episode_start: NDArray[np.bool_] | None = None,
        deterministic: bool = True,
    ) -> tuple[NDArray[np.float32], None]:
        """Random actions; ``deterministic`` is ignored, as the policy has no mode to take."""
        del state, episode_start, deterministic
        shape = _action_shape(observation)
        return self._rng.uniform(-1.0, 1.0, size=shape).astype(np.float32), None
