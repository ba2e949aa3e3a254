"""The real-time database (RTDB): what each robot publishes and what its mates have received.

Every control period each robot publishes its pose, velocity and latest target observation
(position and covariance, or nothing). A mate reads that entry ``latency_steps`` periods later;
each message from one robot to one mate is lost with ``drop_probability``, in which case the
mate keeps the last entry it did receive (and its age grows). At reset the history is filled
with the first publication and delivered to everyone: the robots were already talking before
the episode started.
"""

from __future__ import annotations

from collections import deque
from typing import Any, NamedTuple

import numpy as np
from numba import njit
from numpy.typing import NDArray

from envs.config import RTDBConfig


class Publication(NamedTuple):
    """One control period's entries of all robots, stacked on the first axis (writer).

    :class:`RTDB`'s received copies are the same fields with a reader axis in front (its
    :attr:`RTDB.board`), and compiled code takes either as a plain tuple in this order.
    """

    time_s: float
    pose: NDArray[np.float64]
    """``(N, 3)`` x, y, theta."""
    velocity: NDArray[np.float64]
    """``(N, 3)`` vx, vy, omega."""
    observed: NDArray[np.bool_]
    """``(N,)`` whether the writer saw the target this period."""
    observation: NDArray[np.float64]
    """``(N, 2)`` observed target position (undefined where not observed)."""
    covariance: NDArray[np.float64]
    """``(N, 2, 2)`` covariance of the observation."""


class RTDB:
    """Received copies ``[reader, writer]`` of every robot's published entry."""

    def __init__(self, config: RTDBConfig, rng: np.random.Generator) -> None:
        self.config = config
        self.rng = rng

    def reset(self, first: Publication) -> None:
        n = len(first.pose)
        self.n_robots = n
        self._history: deque[Publication] = deque(
            [first] * (self.config.latency_steps + 1), maxlen=self.config.latency_steps + 1
        )
        self.time_s = np.full((n, n), first.time_s)
        self.pose = np.broadcast_to(first.pose, (n, n, 3)).copy()
        self.velocity = np.broadcast_to(first.velocity, (n, n, 3)).copy()
        self.observed = np.broadcast_to(first.observed, (n, n)).copy()
        self.observation = np.broadcast_to(first.observation, (n, n, 2)).copy()
        self.covariance = np.broadcast_to(first.covariance, (n, n, 2, 2)).copy()
        self.fresh = self.observed.copy()
        """``(reader, writer)``: an observation arrived this period and is not fused yet."""
        np.fill_diagonal(self.fresh, False)
        self.received = np.ones((n, n), dtype=bool)

    @property
    def board(self) -> tuple[NDArray[Any], ...]:
        """The received copies ``[reader, writer]``, in :class:`Publication`'s field order."""
        return (
            self.time_s,
            self.pose,
            self.velocity,
            self.observed,
            self.observation,
            self.covariance,
        )

    def publish_and_deliver(self, publication: Publication) -> None:
        """Publish this period's entries and deliver the ones whose latency has elapsed."""
        self._history.append(publication)
        n = self.n_robots
        self.received = self.rng.random((n, n)) >= self.config.drop_probability
        _deliver(self.received, tuple(self._history[0]), self.board, self.fresh)


@njit(cache=True)
def _deliver(
    arrives: NDArray[np.bool_], sent: Any, board: Any, fresh: NDArray[np.bool_]
) -> None:  # pragma: no cover - compiled
    """Overwrite the ``[reader, writer]`` copies on ``board`` of the entries ``sent`` (both in
    :class:`Publication`'s field order) that arrive, and mark ``fresh`` the new observations.

    ``arrives`` holds the per-message draws against the drop probability; a robot's own entry
    never arrives (its diagonal is cleared here).
    """
    time_s, pose, velocity, observed, observation, covariance = board
    sent_time_s, sent_pose, sent_velocity, sent_observed, sent_observation, sent_covariance = sent
    n = arrives.shape[0]
    for reader in range(n):
        arrives[reader, reader] = False
        for writer in range(n):
            # The history starts with copies of the reset publication: only a newer entry is news.
            newer = sent_time_s > time_s[reader, writer]
            fresh[reader, writer] = arrives[reader, writer] and newer and sent_observed[writer]
            if not arrives[reader, writer]:
                continue
            time_s[reader, writer] = sent_time_s
            pose[reader, writer] = sent_pose[writer]
            velocity[reader, writer] = sent_velocity[writer]
            observed[reader, writer] = sent_observed[writer]
            observation[reader, writer] = sent_observation[writer]
            covariance[reader, writer] = sent_covariance[writer]
