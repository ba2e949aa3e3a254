"""Everything after physics, for every world of a batch, in one compiled call.

:func:`perceive_and_score` is what :class:`envs.env.TargetTrackingEnv` does after
``World.step`` (``_sense``, ``RTDB.publish_and_deliver``, ``_fuse``, ``_weighted_terms``,
``_observations`` and the reward), for all worlds of an :class:`envs.vector.BatchedTargetTracking`
at once. It calls the same compiled functions the single env calls (camera readings, RTDB
delivery, CTE fusion, the stage-cost terms, the observation writer) on each world's slice of
stacked arrays, so each world computes what the single env computes, bit for bit; the equality
test in ``tests/envs/test_vector.py`` holds it to that. The RTDB's history of publications is a
ring buffer per world instead of a deque. :func:`draw_period` makes every world's random draws
of a step in one compiled call.
"""

from __future__ import annotations

from typing import Any, NamedTuple

import numpy as np
from numba import njit
from numpy.typing import NDArray

from envs.cost import team_weighted_terms
from envs.cte import _predict_and_fuse
from envs.layout import fill_observations
from envs.rtdb import _deliver
from envs.sensing import camera_readings


class WorldState(NamedTuple):
    """What :class:`envs.physics.WorldBatch` holds of every world after physics (``E`` worlds,
    ``N`` robots, ``K`` capsules)."""

    time_s: NDArray[np.float64]
    """``(E,)``"""
    robot_pose: NDArray[np.float64]
    """``(E, N, 3)``"""
    robot_velocity: NDArray[np.float64]
    """``(E, N, 3)``"""
    target_xy: NDArray[np.float64]
    """``(E, 2)``"""
    target_velocity: NDArray[np.float64]
    """``(E, 2)``"""
    capsules: NDArray[np.float64]
    """``(E, K, 5)``"""
    capsule_velocity: NDArray[np.float64]
    """``(E, K, 2)``"""
    visible: NDArray[np.bool_]
    """``(E, N)`` who sees the ball."""
    contacts: NDArray[np.int64]
    """``(E, N, contact kinds)`` this step's contacts."""
    command: NDArray[np.float64]
    """``(E, N, 3)`` the command applied this step."""


class Controls(NamedTuple):
    """The robots' actions and the draws of this step."""

    previous_command: NDArray[np.float64]
    """``(E, N, 3)`` last step's command (the effort term's reference), updated here."""
    last_action: NDArray[np.float64]
    """``(E, N, 3)`` the normalised action (observed)."""
    alive: NDArray[np.bool_]
    """``(E, N)`` robots not done."""
    draws: NDArray[np.float64]
    """``(E, N, 2)`` the camera's ``standard_normal((N, 2))``."""
    message_draws: NDArray[np.float64]
    """``(E, N, N)`` the RTDB's ``random((N, N))``."""


class Sharing(NamedTuple):
    """The RTDB of every world: a ring buffer of publications and the received copies."""

    head: NDArray[np.int64]
    """``(E,)`` the history slot of the oldest publication."""
    history: tuple[Any, ...]
    """:class:`envs.rtdb.Publication`'s fields, shaped ``(E, H, N, ...)``; ``H`` = latency + 1."""
    board: tuple[Any, ...]
    """:attr:`envs.rtdb.RTDB.board`'s fields, shaped ``(E, N, N, ...)``."""
    fresh: NDArray[np.bool_]
    """``(E, N, N)`` :attr:`envs.rtdb.RTDB.fresh`."""


class Scoring(NamedTuple):
    """Constants of the sensing, the reward and the observation."""

    noise_coefficients: NDArray[np.float64]
    noise_enabled: bool
    drop_probability: float
    robot_radius_m: float
    cost_constants: NDArray[np.void]
    single_robot_determinant: float
    cost_scale: float
    contact_penalty: float
    offsets: NDArray[np.int64]
    """:func:`envs.layout.field_offsets`."""
    mate_index: NDArray[np.intp]
    max_unseen_time_s: float


class Outputs(NamedTuple):
    """What the call writes for every world, besides the state it updates."""

    measured_distance: NDArray[np.float64]
    """``(E, N)``"""
    measured_position: NDArray[np.float64]
    """``(E, N, 2)``"""
    measured_covariance: NDArray[np.float64]
    """``(E, N, 2, 2)``"""
    terms: NDArray[np.float64]
    """``(E, N, 7)`` weighted stage-cost terms."""
    clearance: NDArray[np.float64]
    """``(E, N, K)``"""
    target_distance: NDArray[np.float64]
    """``(E, N)``"""
    merged_covariance_det: NDArray[np.float64]
    """``(E,)``"""
    observation: NDArray[np.float32]
    """``(E, N, size)``"""
    reward: NDArray[np.float64]
    """``(E, N)``"""


@njit(cache=True)
def perceive_and_score(
    active: NDArray[np.bool_],
    first: bool,
    world: Any,
    controls: Any,
    sharing: Any,
    tracks: Any,
    filter_model: Any,
    closed_form_estimator: bool,
    scoring: Any,
    outputs: Any,
) -> None:  # pragma: no cover - compiled
    """Sense, share, fuse, score and observe every active world (in place).

    ``first`` is the reset of those worlds (the RTDB and the CTE start from this period's
    publication, nothing is predicted, the reward is not written); otherwise it is a step.
    ``world``, ``controls``, ``sharing``, ``scoring`` and ``outputs`` are the fields of
    :class:`WorldState`, :class:`Controls`, :class:`Sharing`, :class:`Scoring` and
    :class:`Outputs` as plain tuples (numba types those in C); ``tracks`` and ``filter_model``
    are :attr:`envs.cte.CooperativeTargetEstimator.track` and ``.model`` with a world axis on
    the tracks. ``closed_form_estimator`` fuses with the CTE's closed-form linear algebra
    instead of LAPACK's (:attr:`envs.config.CTEConfig.linear_algebra`).
    """
    w, c, r = WorldState(*world), Controls(*controls), Sharing(*sharing)
    k, o = Scoring(*scoring), Outputs(*outputs)
    known, state, covariance, unseen_time_s = tracks
    n = w.robot_pose.shape[1]
    slots = r.history[0].shape[1]
    for e in range(w.robot_pose.shape[0]):
        if not active[e]:
            continue
        # TargetTrackingEnv._sense
        camera_readings(
            w.robot_pose[e],
            w.target_xy[e],
            c.draws[e],
            k.noise_coefficients,
            k.noise_enabled,
            o.measured_distance[e],
            o.measured_position[e],
            o.measured_covariance[e],
        )
        # The publication goes into the history slot of the oldest entry; at a reset it fills
        # the whole history.
        head = 0 if first else r.head[e]
        for slot in range(head, slots if first else head + 1):
            _publish(e, slot, w, o, r.history)
        if first:
            r.head[e] = 0
            # RTDB.reset: every reader holds every writer's first publication.
            first_publications = _entry(r.history, (e, 0))
            for reader in range(n):
                _receive_all(e, reader, first_publications, r.board)
                for writer in range(n):
                    r.fresh[e, reader, writer] = reader != writer and w.visible[e, writer]
            # CooperativeTargetEstimator.reset
            known[e] = False
            state[e] = 0.0
            covariance[e] = 0.0
            for i in range(n):
                unseen_time_s[e, i] = 0.0
                for j in range(4):
                    covariance[e, i, j, j] = 1.0
        else:
            oldest = (head + 1) % slots
            r.head[e] = oldest
            arrives = c.message_draws[e] >= k.drop_probability
            _deliver(arrives, _entry(r.history, (e, oldest)), _entry(r.board, (e,)), r.fresh[e])
        # TargetTrackingEnv._fuse
        board = _entry(r.board, (e,))
        _predict_and_fuse(
            not first,
            (known[e], state[e], covariance[e], unseen_time_s[e]),
            filter_model,
            (
                w.visible[e],
                o.measured_position[e],
                o.measured_covariance[e],
                w.time_s[e],
                board[3] if first else r.fresh[e],
                board[4],
                board[5],
                board[0],
            ),
            closed_form_estimator,
        )
        # TargetTrackingEnv._weighted_terms
        team_c = team_weighted_terms(
            w.robot_pose[e],
            w.target_xy[e],
            w.target_velocity[e],
            w.capsules[e],
            w.command[e],
            c.previous_command[e],
            k.robot_radius_m,
            k.cost_constants,
            o.terms[e],
            o.clearance[e],
            o.target_distance[e],
        )
        o.merged_covariance_det[e] = team_c * k.single_robot_determinant
        c.previous_command[e] = w.command[e]
        # TargetTrackingEnv._observations
        o.observation[e] = 0.0
        fill_observations(
            o.observation[e],
            k.offsets,
            w.robot_pose[e],
            w.robot_velocity[e],
            c.last_action[e],
            k.mate_index,
            board[1],
            board[2],
            board[0],
            w.time_s[e],
            known[e],
            state[e],
            covariance[e],
            w.visible[e],
            unseen_time_s[e],
            k.max_unseen_time_s,
            w.capsules[e],
            w.capsule_velocity[e],
            o.clearance[e],
        )
        if first:
            continue
        # TargetTrackingEnv.step's reward, summed left to right as it sums
        for i in range(n):
            if not c.alive[e, i]:
                o.reward[e, i] = 0.0
                continue
            cost = o.terms[e, i, 0]
            for t in range(1, o.terms.shape[2]):
                cost += o.terms[e, i, t]
            total_contacts = 0
            for kind in range(w.contacts.shape[2]):
                total_contacts += w.contacts[e, i, kind]
            o.reward[e, i] = -cost / k.cost_scale - k.contact_penalty * total_contacts


@njit(cache=True)
def draw_period(
    generators: Any,
    random_walk: bool,
    walk_std: float,
    walk_noise: NDArray[np.float64],
    draws: NDArray[np.float64],
    message_draws: NDArray[np.float64],
) -> None:  # pragma: no cover - compiled
    """Every world's random draws of one step, from its own generator, in the single env's
    order: the random walk's ``normal(0, walk_std, 2)`` (``World.step``, if ``random_walk``),
    the camera noise ``standard_normal((N, 2))`` (``_sense``), the message drops
    ``random((N, N))`` (RTDB). ``generators`` is a typed list of ``np.random.Generator``;
    numba draws with NumPy's algorithms from the same bit generators, so the streams are
    NumPy's."""
    for e in range(len(generators)):
        generator = generators[e]
        if random_walk:
            walk = generator.normal(0.0, walk_std, size=2)
            walk_noise[e, 0] = walk[0]
            walk_noise[e, 1] = walk[1]
        for i in range(draws.shape[1]):
            for k in range(draws.shape[2]):
                draws[e, i, k] = generator.standard_normal()
        for i in range(message_draws.shape[1]):
            for k in range(message_draws.shape[2]):
                message_draws[e, i, k] = generator.random()


@njit(cache=True)
def _entry(fields: Any, index: Any) -> Any:  # pragma: no cover - compiled
    """The six :class:`envs.rtdb.Publication` arrays of ``fields``, each indexed by the tuple
    ``index``."""
    return (
        fields[0][index],
        fields[1][index],
        fields[2][index],
        fields[3][index],
        fields[4][index],
        fields[5][index],
    )


@njit(cache=True)
def _publish(
    e: int, slot: int, world: WorldState, outputs: Outputs, history: Any
) -> None:  # pragma: no cover - compiled
    """Write world ``e``'s publication of this period into its ``history`` ``slot``."""
    history[0][e, slot] = world.time_s[e]
    history[1][e, slot] = world.robot_pose[e]
    history[2][e, slot] = world.robot_velocity[e]
    history[3][e, slot] = world.visible[e]
    history[4][e, slot] = outputs.measured_position[e]
    history[5][e, slot] = outputs.measured_covariance[e]


@njit(cache=True)
def _receive_all(e: int, reader: int, sent: Any, board: Any) -> None:  # pragma: no cover
    """World ``e``'s ``reader`` holds every writer's entry of ``sent`` on the ``board``."""
    board[0][e, reader] = sent[0]
    board[1][e, reader] = sent[1]
    board[2][e, reader] = sent[2]
    board[3][e, reader] = sent[3]
    board[4][e, reader] = sent[4]
    board[5][e, reader] = sent[5]
