"""The env's one-call kernels against the forms they replace.

The env computes its camera readings, RTDB delivery and CTE fusion in a few compiled calls for
speed. The camera's readings and the RTDB are pinned bit for bit to their public, vectorised
forms; the camera's covariances and the CTE's fusion to the numpy references of tests/oracles.py
at ``rtol`` 1e-12. The reward kernel
is tested in tests/envs/test_cost.py.
"""

from __future__ import annotations

import numpy as np
import pytest

from envs import NoiseModel
from envs.config import CTEConfig, RTDBConfig
from envs.cte import CooperativeTargetEstimator, TeamMeasurements
from envs.kinematics import OmniModel
from envs.rtdb import RTDB, Publication
from envs.sensing import camera_readings
from tests import oracles

NOISE = NoiseModel()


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
        expected_covariance = oracles.observation_covariance(pose[:, 0:2], target, NOISE)
        np.testing.assert_allclose(covariance, expected_covariance, rtol=oracles.RTOL, atol=1e-18)


def test_action_rows_equal_the_broadcasting_form():
    model = OmniModel()
    rng = np.random.default_rng(0)
    action = rng.uniform(-1.2, 1.2, (200, 3))
    keep = rng.random(200) < 0.8
    expected = np.where(keep[:, None], model.action_to_command(action), 0.0)
    np.testing.assert_array_equal(model.action_rows_to_command(action, keep), expected)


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
    """RTDB in place + fuse_team against np.where delivery + the numpy CTE, over an episode."""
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
            TeamMeasurements(
                publication.observed,
                publication.observation,
                publication.covariance,
                publication.time_s,
                rtdb.fresh,
                rtdb.observation,
                rtdb.covariance,
                rtdb.time_s,
            ),
        )
        oracles.cte_predict(slow)
        valid = rtdb.fresh.copy()
        np.fill_diagonal(valid, publication.observed)
        oracles.cte_update(
            slow,
            valid,
            np.where(own_slot[..., None], publication.observation[None], rtdb.observation),
            np.where(own_slot[..., None, None], publication.covariance[None], rtdb.covariance),
            np.where(own_slot, 0.0, publication.time_s - rtdb.time_s),
        )
        np.testing.assert_array_equal(fast.known, slow.known)
        np.testing.assert_array_equal(fast.unseen_time_s, slow.unseen_time_s)
        for name in ("state", "covariance"):
            np.testing.assert_allclose(
                getattr(fast, name), getattr(slow, name), rtol=oracles.RTOL, atol=1e-15
            )
        # Both trajectories continue from the fast one, so that rounding cannot accumulate.
        slow.state[:], slow.covariance[:] = fast.state, fast.covariance
