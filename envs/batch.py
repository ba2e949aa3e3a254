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

from typing import Any

import numpy as np
from numba import njit
from numpy.typing import NDArray

from envs.cost import team_weighted_terms
from envs.cte import _predict_and_fuse
from envs.layout import fill_observations
from envs.rtdb import _deliver
from envs.sensing import camera_readings


@njit(cache=True)
def perceive_and_score(
    active: NDArray[np.bool_],
    first: bool,
    time_s: NDArray[np.float64],
    robot_pose: NDArray[np.float64],
    robot_velocity: NDArray[np.float64],
    target_xy: NDArray[np.float64],
    target_velocity: NDArray[np.float64],
    capsules: NDArray[np.float64],
    capsule_velocity: NDArray[np.float64],
    visible: NDArray[np.bool_],
    contacts: NDArray[np.int64],
    command: NDArray[np.float64],
    previous_command: NDArray[np.float64],
    last_action: NDArray[np.float64],
    alive: NDArray[np.bool_],
    draws: NDArray[np.float64],
    message_draws: NDArray[np.float64],
    noise_coefficients: NDArray[np.float64],
    noise_enabled: bool,
    drop_probability: float,
    history_head: NDArray[np.int64],
    history_time_s: NDArray[np.float64],
    history_pose: NDArray[np.float64],
    history_velocity: NDArray[np.float64],
    history_observed: NDArray[np.bool_],
    history_observation: NDArray[np.float64],
    history_covariance: NDArray[np.float64],
    rtdb_time_s: NDArray[np.float64],
    rtdb_pose: NDArray[np.float64],
    rtdb_velocity: NDArray[np.float64],
    rtdb_observed: NDArray[np.bool_],
    rtdb_observation: NDArray[np.float64],
    rtdb_covariance: NDArray[np.float64],
    rtdb_fresh: NDArray[np.bool_],
    cte_known: NDArray[np.bool_],
    cte_state: NDArray[np.float64],
    cte_covariance: NDArray[np.float64],
    cte_unseen_time_s: NDArray[np.float64],
    cte_transition: NDArray[np.float64],
    cte_process: NDArray[np.float64],
    cte_numbers: NDArray[np.float64],
    closed_form_estimator: bool,
    robot_radius_m: float,
    cost_constants: NDArray[np.void],
    single_robot_determinant: float,
    cost_scale: float,
    contact_penalty: float,
    offsets: NDArray[np.int64],
    mate_index: NDArray[np.intp],
    max_unseen_time_s: float,
    measured_distance: NDArray[np.float64],
    measured_position: NDArray[np.float64],
    measured_covariance: NDArray[np.float64],
    terms: NDArray[np.float64],
    clearance: NDArray[np.float64],
    target_distance: NDArray[np.float64],
    merged_covariance_det: NDArray[np.float64],
    observation: NDArray[np.float32],
    reward: NDArray[np.float64],
) -> None:  # pragma: no cover - compiled
    """Sense, share, fuse, score and observe every active world (in place).

    ``first`` is the reset of those worlds (the RTDB and the CTE start from this period's
    publication, nothing is predicted, the reward is not written); otherwise it is a step.
    Arrays are stacked on a leading world axis ``E`` and, after it, shaped as the single env's
    (``N`` robots, ``H`` = latency + 1 publications of history, ``K`` capsules). ``draws`` and
    ``message_draws`` are the world's ``standard_normal((N, 2))`` and ``random((N, N))`` of
    this period. ``cte_numbers`` is ``[max position variance, period, gate^2, initial velocity
    variance]``; ``closed_form_estimator`` fuses with the CTE's closed-form linear algebra
    instead of LAPACK's (equal to about 1e-15, not to the bit; see :mod:`envs.cte`).
    """
    n = robot_pose.shape[1]
    slots = history_time_s.shape[1]
    max_position_variance, period_s = cte_numbers[0], cte_numbers[1]
    gate_sq, initial_velocity_var = cte_numbers[2], cte_numbers[3]
    for e in range(robot_pose.shape[0]):
        if not active[e]:
            continue
        # TargetTrackingEnv._sense
        camera_readings(
            robot_pose[e],
            target_xy[e],
            draws[e],
            noise_coefficients,
            noise_enabled,
            measured_distance[e],
            measured_position[e],
            measured_covariance[e],
        )
        # The publication goes into the history slot of the oldest entry; at a reset it fills
        # the whole history.
        head = 0 if first else history_head[e]
        for slot in range(head, slots if first else head + 1):
            _publish(
                e,
                slot,
                time_s,
                robot_pose,
                robot_velocity,
                visible,
                measured_position,
                measured_covariance,
                history_time_s,
                history_pose,
                history_velocity,
                history_observed,
                history_observation,
                history_covariance,
            )
        if first:
            history_head[e] = 0
            # RTDB.reset: every reader holds every writer's first publication.
            for reader in range(n):
                for writer in range(n):
                    rtdb_time_s[e, reader, writer] = time_s[e]
                    rtdb_pose[e, reader, writer] = robot_pose[e, writer]
                    rtdb_velocity[e, reader, writer] = robot_velocity[e, writer]
                    rtdb_observed[e, reader, writer] = visible[e, writer]
                    rtdb_observation[e, reader, writer] = measured_position[e, writer]
                    rtdb_covariance[e, reader, writer] = measured_covariance[e, writer]
                    rtdb_fresh[e, reader, writer] = reader != writer and visible[e, writer]
            # CooperativeTargetEstimator.reset
            cte_known[e] = False
            cte_state[e] = 0.0
            cte_covariance[e] = 0.0
            for i in range(n):
                cte_unseen_time_s[e, i] = 0.0
                for k in range(4):
                    cte_covariance[e, i, k, k] = 1.0
        else:
            oldest = (head + 1) % slots
            history_head[e] = oldest
            arrives = message_draws[e] >= drop_probability
            _deliver(
                arrives,
                history_time_s[e, oldest],
                history_pose[e, oldest],
                history_velocity[e, oldest],
                history_observed[e, oldest],
                history_observation[e, oldest],
                history_covariance[e, oldest],
                rtdb_time_s[e],
                rtdb_pose[e],
                rtdb_velocity[e],
                rtdb_observed[e],
                rtdb_observation[e],
                rtdb_covariance[e],
                rtdb_fresh[e],
            )
        # TargetTrackingEnv._fuse
        _predict_and_fuse(
            not first,
            cte_state[e],
            cte_covariance[e],
            cte_known[e],
            cte_unseen_time_s[e],
            cte_transition,
            cte_process,
            max_position_variance,
            period_s,
            visible[e],
            measured_position[e],
            measured_covariance[e],
            time_s[e],
            rtdb_observed[e] if first else rtdb_fresh[e],
            rtdb_observation[e],
            rtdb_covariance[e],
            rtdb_time_s[e],
            gate_sq,
            initial_velocity_var,
            closed_form_estimator,
        )
        # TargetTrackingEnv._weighted_terms
        team_c = team_weighted_terms(
            robot_pose[e],
            target_xy[e],
            target_velocity[e],
            capsules[e],
            command[e],
            previous_command[e],
            robot_radius_m,
            cost_constants,
            terms[e],
            clearance[e],
            target_distance[e],
        )
        merged_covariance_det[e] = team_c * single_robot_determinant
        previous_command[e] = command[e]
        # TargetTrackingEnv._observations
        observation[e] = 0.0
        fill_observations(
            observation[e],
            offsets,
            robot_pose[e],
            robot_velocity[e],
            last_action[e],
            mate_index,
            rtdb_pose[e],
            rtdb_velocity[e],
            rtdb_time_s[e],
            time_s[e],
            cte_known[e],
            cte_state[e],
            cte_covariance[e],
            visible[e],
            cte_unseen_time_s[e],
            max_unseen_time_s,
            capsules[e],
            capsule_velocity[e],
            clearance[e],
        )
        if first:
            continue
        # TargetTrackingEnv.step's reward, summed left to right as it sums
        for i in range(n):
            if not alive[e, i]:
                reward[e, i] = 0.0
                continue
            cost = terms[e, i, 0]
            for t in range(1, terms.shape[2]):
                cost += terms[e, i, t]
            total_contacts = 0
            for kind in range(contacts.shape[2]):
                total_contacts += contacts[e, i, kind]
            reward[e, i] = -cost / cost_scale - contact_penalty * total_contacts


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
def _publish(
    e: int,
    slot: int,
    time_s: NDArray[np.float64],
    robot_pose: NDArray[np.float64],
    robot_velocity: NDArray[np.float64],
    visible: NDArray[np.bool_],
    measured_position: NDArray[np.float64],
    measured_covariance: NDArray[np.float64],
    history_time_s: NDArray[np.float64],
    history_pose: NDArray[np.float64],
    history_velocity: NDArray[np.float64],
    history_observed: NDArray[np.bool_],
    history_observation: NDArray[np.float64],
    history_covariance: NDArray[np.float64],
) -> None:  # pragma: no cover - compiled
    """Write world ``e``'s publication of this period into its history ``slot``."""
    history_time_s[e, slot] = time_s[e]
    history_pose[e, slot] = robot_pose[e]
    history_velocity[e, slot] = robot_velocity[e]
    history_observed[e, slot] = visible[e]
    history_observation[e, slot] = measured_position[e]
    history_covariance[e, slot] = measured_covariance[e]
