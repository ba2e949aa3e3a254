"""The one interface every policy satisfies, its base class, and two trivial policies.

:class:`Controller` mirrors Stable-Baselines3's ``predict`` so SB3's ``evaluate_policy`` and the
project's evaluator take any of them; third-party policies need only satisfy it. The project's
own policies derive from :class:`Policy`, which writes ``predict``'s single-or-batch dispatch and
clipping once and calls each policy's ``_predict_batch``. An observation is one robot's flat
observation ``(size,)`` or a batch ``(B, size)``; the action is the normalised action in
``[-1, 1]^3``, ``(3,)`` or ``(B, 3)``.
"""

from __future__ import annotations

from abc import ABC, abstractmethod
from typing import Any, NamedTuple, Protocol, runtime_checkable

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


class PredictCall(NamedTuple):
    """What :meth:`Policy.predict` hands a policy's ``_predict_batch``, checked."""

    observations: NDArray[np.floating]
    """``(B, size)`` the rows to act on."""
    state: Any
    """The state the caller passed (``None``: the policy's default)."""
    episode_start: NDArray[np.bool_] | None
    """``(B,)`` rows that start a new episode, if given."""
    deterministic: bool
    """The mode of the action distribution instead of a draw."""


Prediction = tuple[NDArray[np.floating], Any]
"""Actions ``(B, 3)`` (clipped by :meth:`Policy.predict`) and the next state."""


class Policy(ABC):
    """The base every policy of this project derives from: :meth:`predict` written once.

    :meth:`predict` takes one observation ``(size,)`` or a batch ``(B, size)``, checks its shape,
    hands the batch to the policy's own :meth:`_predict_batch` and clips the actions to
    ``[-1, 1]`` as float32, returning the single row for a single observation (SB3's
    ``BasePolicy.predict`` does the same dispatch). ``state`` is SB3's recurrent state: what
    :meth:`_predict_batch` returns is handed back, and the caller passes it to the next call.

    Args:
        observation_size: the flat observation size the policy takes (``None``: any size).
    """

    def __init__(self, observation_size: int | None = None) -> None:
        self.observation_size = observation_size

    def reset(self, seed: int | None = None) -> None:
        """Start a new episode; ``seed`` reseeds a stochastic policy (ignored by default)."""
        del seed

    def predict(
        self,
        observation: NDArray[np.floating],
        state: Any = None,
        episode_start: NDArray[np.bool_] | None = None,
        deterministic: bool = True,
    ) -> tuple[NDArray[np.float32], Any]:
        """Action ``(3,)`` or ``(B, 3)`` for observation ``(size,)`` or ``(B, size)``, and state.

        Args:
            observation: one robot's flat observation, or a batch of rows.
            state: the state a previous call returned (``None``: the policy's default).
            episode_start: ``(B,)`` rows that start a new episode (SB3's flag).
            deterministic: the mode of the action distribution instead of a draw.

        Raises:
            ValueError: an observation of another shape, or an ``episode_start`` that does not
                hold one flag per row.
        """
        obs = np.asarray(observation)
        size = self.observation_size
        if obs.ndim not in (1, 2) or (size is not None and obs.shape[-1] != size):
            expected = "size" if size is None else str(size)
            raise ValueError(
                f"expected an observation ({expected},) or (B, {expected}), got {obs.shape}"
            )
        single = obs.ndim == 1
        batch = obs[None] if single else obs
        starts = None
        if episode_start is not None:
            starts = np.asarray(episode_start, dtype=bool).reshape(-1)
            if starts.shape != (batch.shape[0],):
                raise ValueError(
                    f"episode_start must hold one flag per row ({batch.shape[0]}), "
                    f"got shape {np.shape(episode_start)}"
                )
        actions, state = self._predict_batch(PredictCall(batch, state, starts, deterministic))
        actions = np.clip(actions, -1.0, 1.0).astype(np.float32, copy=False)
        return (actions[0] if single else actions), state

    @abstractmethod
    def _predict_batch(self, call: PredictCall) -> Prediction:
        """Actions ``(B, 3)`` (clipped by :meth:`predict`) and the next state for ``(B, size)``."""


class ZeroPolicy(Policy):
    """Always the zero normalised action: the stop command when the bounds are symmetric."""

    def _predict_batch(self, call: PredictCall) -> Prediction:
        return np.zeros((len(call.observations), ACTION_SIZE), dtype=np.float32), None


class RandomPolicy(Policy):
    """Uniform random actions in ``[-1, 1]^3`` from its own seeded generator.

    ``deterministic`` is ignored, as the policy has no mode to take.

    Args:
        seed: seed of the generator; :meth:`reset` with a seed reseeds it.
    """

    def __init__(self, seed: int | None = None) -> None:
        super().__init__()
        self._rng = np.random.default_rng(seed)

    def reset(self, seed: int | None = None) -> None:
        if seed is not None:
            self._rng = np.random.default_rng(seed)

    def _predict_batch(self, call: PredictCall) -> Prediction:
        shape = (len(call.observations), ACTION_SIZE)
        return self._rng.uniform(-1.0, 1.0, size=shape).astype(np.float32), None
