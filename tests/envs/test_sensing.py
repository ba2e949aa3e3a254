"""The camera noise model, the samples the env draws from it, and the merged covariance."""

from __future__ import annotations

import numpy as np
import pytest

from envs import NoiseModel, RobotStart, Scenario
from envs.cost.terms import covariance_value, information_sum, merged_entries
from envs.sensing import aligned_entries
from tests import oracles

NOISE = NoiseModel()


def _aligned(observer, target, inverse=False):
    """The compiled covariance (or information) of ``target`` seen from ``observer``, 2x2."""
    xx, xy, yy = aligned_entries(
        target[0] - observer[0], target[1] - observer[1], NOISE.coefficients, inverse
    )
    return np.array([[xx, xy], [xy, yy]])


@pytest.mark.filterwarnings("error::RuntimeWarning")
@pytest.mark.parametrize("bearing", [0.0, 0.7, np.pi / 2, 2.5, -1.2])
@pytest.mark.parametrize("distance", [0.0, 1.0, 3.5])
def test_covariance_is_aligned_with_the_line_of_sight(bearing, distance):
    direction = np.array([np.cos(bearing), np.sin(bearing)])
    observer = np.array([0.3, -0.4])
    target = observer + distance * direction
    covariance = _aligned(observer, target)
    reference = oracles.observation_covariance(observer, target, NOISE)
    np.testing.assert_allclose(covariance, reference, rtol=oracles.RTOL, atol=1e-18)
    radial, tangential = NOISE.std(distance)
    np.testing.assert_allclose(covariance, covariance.T)
    if distance > 0:
        np.testing.assert_allclose(covariance @ direction, radial**2 * direction, atol=1e-12)
        across = np.array([-direction[1], direction[0]])
        np.testing.assert_allclose(covariance @ across, tangential**2 * across, atol=1e-12)
    assert np.linalg.det(covariance) == pytest.approx(NOISE.single_robot_determinant(distance))


def test_standard_deviations_follow_the_design():
    radial, tangential = NOISE.std(np.array([0.0, 2.0]))
    np.testing.assert_allclose(radial, [0.02, 0.10])
    np.testing.assert_allclose(tangential, [0.01, 0.05])


def test_information_is_the_inverse_covariance():
    rng = np.random.default_rng(0)
    observers, targets = rng.uniform(-3, 3, (20, 2)), rng.uniform(-3, 3, (20, 2))
    for observer, target in zip(observers, targets, strict=True):
        product = _aligned(observer, target) @ _aligned(observer, target, inverse=True)
        np.testing.assert_allclose(product, np.eye(2), atol=1e-9)


def test_env_samples_have_the_model_covariance(make_env):
    # A robot 2 m from the ball, on a diagonal; _sense() is one period's camera reading.
    scenario = Scenario(
        robots=(RobotStart(x=-1.414, y=-1.414), RobotStart(x=-3.3, y=2.4)), target_start=(0, 0)
    )
    env, _, _ = make_env(scenario)
    samples = np.array([env._sense().observation[0] for _ in range(3000)])
    expected = oracles.observation_covariance(
        env.world.robot_pose[0, 0:2], env.world.target_xy, NOISE
    )
    np.testing.assert_allclose(samples.mean(axis=0), env.world.target_xy, atol=0.01)
    np.testing.assert_allclose(np.cov(samples.T), expected, rtol=0.1, atol=2e-4)


def _merged_determinant(robot, mates, mask, target):
    """det of the merged covariance as the compiled cost computes it."""
    coefficients = NOISE.coefficients
    mates_information = information_sum(mates, mask, target[0], target[1], coefficients)
    information = merged_entries(
        target[0] - robot[0], target[1] - robot[1], mates_information, coefficients
    )
    return covariance_value(information, 1.0)


def test_merged_covariance_is_smallest_at_perpendicular_bearings():
    target = np.zeros(2)
    robot = np.array([1.0, 0.0])
    angles = np.linspace(0.0, np.pi, 181)
    mates = np.stack([np.cos(angles), np.sin(angles)], axis=1)[:, None, :]
    one_mate = np.ones(1, dtype=bool)
    determinant = np.array([_merged_determinant(robot, m, one_mate, target) for m in mates])
    assert np.degrees(angles[np.argmin(determinant)]) == pytest.approx(90.0)
    assert determinant[0] == pytest.approx(determinant[-1])
    # Two robots on one line at one distance halve the covariance: a quarter of the determinant.
    assert determinant[0] == pytest.approx(NOISE.single_robot_determinant(1.0) / 4)


def test_masked_mates_do_not_count():
    robot, target = np.array([1.0, 0.0]), np.zeros(2)
    mates = np.array([[0.0, 1.0], [-1.0, 0.0]])
    alone = _merged_determinant(robot, mates, np.array([False, False]), target)
    assert alone == pytest.approx(NOISE.single_robot_determinant(1.0), rel=1e-12)
    one = _merged_determinant(robot, mates, np.array([True, False]), target)
    assert one < alone / 4
