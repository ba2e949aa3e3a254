"""The env's one-call kernels give bit for bit what the term-by-term functions give.

The env computes its reward, camera readings, RTDB delivery and CTE fusion in a few compiled
calls for speed; these tests pin each to the public, vectorised forms it replaces, with exact
equality (the env's outputs must not depend on which path computed them).
"""

from __future__ import annotations

import numpy as np
import pytest

from envs import CostParams, NoiseModel
from envs.config import CTEConfig, RTDBConfig
from envs.cost_terms import (
    avoidance_penalty,
    covariance_term,
    distance_term,
    effort_term,
    mate_clearance,
    orientation_term,
    position_term,
    protection_weights,
    team_constants,
    team_weighted_terms,
)
from envs.cte import CooperativeTargetEstimator
from envs.geometry import capsule_clearance
from envs.kinematics import OmniModel
from envs.rtdb import RTDB, Publication
from envs.sensing import camera_readings

NOISE = NoiseModel()
PARAM_SETS = [
    CostParams(),
    CostParams(protection_zones=False),
    CostParams(avoidance_form="inverse_square"),
    CostParams(avoidance_form="repulsive", position_coefficient=-0.7071),
]


def _reference_terms(pose, target, target_velocity, capsules, command, previous, params):
    """The env's stage-cost terms as the vectorised term functions compute them."""
    n, radius = len(pose), 0.25
    xy = pose[:, 0:2]
    mate_index = np.array([[j for j in range(n) if j != i] for i in range(n)], dtype=np.intp)
    mate_index = mate_index.reshape(n, n - 1)
    clearance = capsule_clearance(xy, capsules, radius)
    capsule_mask = np.ones(clearance.shape, dtype=bool)
    mates = mate_clearance(xy, xy[mate_index], radius)
    mate_mask = np.ones(mates.shape, dtype=bool)
    c = covariance_term(xy[0], xy[1:], mate_mask[0], target, NOISE, params)
    terms = np.empty((n, 7))
    terms[:, 0] = c
    terms[:, 1] = distance_term(xy, target, params)
    terms[:, 2] = orientation_term(xy, pose[:, 2], target)
    terms[:, 3] = position_term(xy, target, target_velocity, params)
    terms[:, 4] = avoidance_penalty(mates, mate_mask, params.mate_distance_m, params)
    terms[:, 5] = avoidance_penalty(clearance, capsule_mask, params.obstacle_distance_m, params)
    terms[:, 6] = effort_term(command[:, None, :], previous)
    weights = protection_weights(params, mates, mate_mask, clearance, capsule_mask)
    return terms * weights, clearance, float(c)


@pytest.mark.parametrize("params", PARAM_SETS)
@pytest.mark.parametrize("n_robots", [1, 2, 3, 8])
def test_team_weighted_terms_equal_the_term_functions(params, n_robots):
    rng = np.random.default_rng(n_robots)
    constants = team_constants(params, NOISE)
    for _ in range(50):
        # Crowded scenes, so protection zones and contacts occur.
        pose = np.concatenate(
            [rng.uniform(-2, 2, (n_robots, 2)), rng.uniform(-4, 4, (n_robots, 1))], axis=1
        )
        target = rng.uniform(-2, 2, 2)
        target_velocity = rng.uniform(-0.5, 0.5, 2)
        capsules = np.concatenate(
            [rng.uniform(-3, 3, (5, 4)), rng.uniform(0.0, 0.4, (5, 1))], axis=1
        )
        command, previous = rng.uniform(-1.5, 1.5, (2, n_robots, 3))
        expected, expected_clearance, expected_c = _reference_terms(
            pose, target, target_velocity, capsules, command, previous, params
        )
        terms = np.empty((n_robots, 7))
        clearance = np.empty((n_robots, len(capsules)))
        distance = np.empty(n_robots)
        c = team_weighted_terms(
            pose,
            target,
            target_velocity,
            capsules,
            command,
            previous,
            0.25,
            constants,
            terms,
            clearance,
            distance,
        )
        np.testing.assert_array_equal(terms, expected)
        np.testing.assert_array_equal(clearance, expected_clearance)
        np.testing.assert_array_equal(distance, np.hypot(*(target - pose[:, 0:2]).T))
        assert c == expected_c


@pytest.mark.parametrize("noise_enabled", [True, False])
def test_camera_readings_equal_the_noise_model(noise_enabled):
    rng = np.random.default_rng(0)
    for _ in range(50):
        pose = rng.uniform(-4, 4, (3, 3))
        target = rng.uniform(-4, 4, 2)
        draws = rng.standard_normal((3, 2))
        distance, observation, covariance = np.empty(3), np.empty((3, 2)), np.empty((3, 2, 2))
        camera_readings(
            pose,
            target,
            draws,
            NOISE.coefficients,
            noise_enabled,
            distance,
            observation,
            covariance,
        )
        to_target = target - pose[:, 0:2]
        expected_distance = np.sqrt(np.einsum("ni,ni->n", to_target, to_target))
        expected = np.empty((3, 2))
        expected[:] = target
        if noise_enabled:
            radial, tangential = NOISE.std(expected_distance)
            along = to_target / np.maximum(expected_distance, 1e-9)[:, None]
            radial_draw, tangential_draw = radial * draws[:, 0], tangential * draws[:, 1]
            expected[:, 0] += radial_draw * along[:, 0] - tangential_draw * along[:, 1]
            expected[:, 1] += radial_draw * along[:, 1] + tangential_draw * along[:, 0]
        np.testing.assert_array_equal(distance, expected_distance)
        np.testing.assert_array_equal(observation, expected)
        np.testing.assert_array_equal(covariance, NOISE.covariance(pose[:, 0:2], target))


def test_rows_of_the_omni_model_equal_its_broadcasting_forms():
    model = OmniModel()
    rng = np.random.default_rng(0)
    action = rng.uniform(-1.2, 1.2, (200, 3))
    keep = rng.random(200) < 0.8
    expected = np.where(keep[:, None], model.action_to_command(action), 0.0)
    np.testing.assert_array_equal(model.action_rows_to_command(action, keep), expected)
    command = rng.uniform(-3, 3, (200, 3))
    np.testing.assert_array_equal(model.saturate_rows(command), model.saturate(command))


def _publication(rng, k, n):
    return Publication(
        time_s=0.04 * k,
        pose=rng.uniform(-3, 3, (n, 3)),
        velocity=rng.uniform(-1, 1, (n, 3)),
        observed=rng.random(n) < 0.7,
        observation=rng.uniform(-3, 3, (n, 2)),
        covariance=np.tile(np.eye(2), (n, 1, 1)) * rng.uniform(0.001, 0.1, (n, 1, 1)),
    )


def test_rtdb_delivery_and_team_fusion_equal_the_array_forms():
    """RTDB in place + fuse_team against np.where delivery + CTE.update, over an episode."""
    n, rng = 3, np.random.default_rng(0)
    config = RTDBConfig(latency_steps=2, drop_probability=0.3)
    rtdb = RTDB(config, np.random.default_rng(1))
    draws_rng = np.random.default_rng(1)
    fast = CooperativeTargetEstimator(n, CTEConfig(), 0.04)
    slow = CooperativeTargetEstimator(n, CTEConfig(), 0.04)
    first = _publication(rng, 0, n)
    rtdb.reset(first)
    history = [first] * 3
    held = {
        name: np.broadcast_to(getattr(first, name), (n, *getattr(first, name).shape)).copy()
        for name in ("pose", "velocity", "observed", "observation", "covariance")
    }
    held_time = np.full((n, n), first.time_s)
    own_slot = np.eye(n, dtype=bool)
    for k in range(1, 120):
        publication = _publication(rng, k, n)
        rtdb.publish_and_deliver(publication)
        history = [*history[1:], publication]
        delayed = history[0]
        arrives = draws_rng.random((n, n)) >= config.drop_probability
        np.fill_diagonal(arrives, False)
        fresh = arrives & (delayed.time_s > held_time) & delayed.observed[None]
        held_time = np.where(arrives, delayed.time_s, held_time)
        for name, value in held.items():
            mask = arrives.reshape(n, n, *([1] * (value.ndim - 2)))
            held[name] = np.where(mask, getattr(delayed, name)[None], value)
        np.testing.assert_array_equal(rtdb.fresh, fresh)
        np.testing.assert_array_equal(rtdb.received, arrives)
        np.testing.assert_array_equal(rtdb.time_s, held_time)
        for name, value in held.items():
            np.testing.assert_array_equal(getattr(rtdb, name), value)

        fast.fuse_team(
            True,
            publication.observed,
            publication.observation,
            publication.covariance,
            publication.time_s,
            rtdb.fresh,
            rtdb.observation,
            rtdb.covariance,
            rtdb.time_s,
        )
        slow.predict()
        valid = rtdb.fresh.copy()
        np.fill_diagonal(valid, publication.observed)
        slow.update(
            valid,
            np.where(own_slot[..., None], publication.observation[None], rtdb.observation),
            np.where(own_slot[..., None, None], publication.covariance[None], rtdb.covariance),
            np.where(own_slot, 0.0, publication.time_s - rtdb.time_s),
        )
        for name in ("state", "covariance", "known", "unseen_time_s"):
            np.testing.assert_array_equal(getattr(fast, name), getattr(slow, name))
