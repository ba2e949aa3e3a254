"""envs/cost/gradients.py: each term's derivative against central differences of the term."""

from __future__ import annotations

import numpy as np
import pytest

from envs.cost import gradients
from envs.cost.terms import (
    avoidance_value,
    covariance_value,
    distance_value,
    effort_value,
    imbalance_value,
    merged_entries,
    orientation_value,
    position_value,
)
from envs.geometry import wrap_angle
from envs.sensing import NoiseModel

H = 1e-7
COEFFICIENTS = NoiseModel().coefficients
RNG = np.random.default_rng(11)
POINTS = [RNG.uniform(-3.0, 3.0, 2) for _ in range(40)]


def _numeric(function, x: float, y: float) -> tuple[float, float]:
    """Central differences of ``function(x, y)`` along x and y."""
    return (
        (function(x + H, y) - function(x - H, y)) / (2 * H),
        (function(x, y + H) - function(x, y - H)) / (2 * H),
    )


def _close(analytic, numeric, tolerance=1e-5):
    analytic, numeric = np.asarray(analytic), np.asarray(numeric)
    assert np.all(np.abs(analytic - numeric) <= tolerance * (1.0 + np.abs(numeric))), (
        analytic,
        numeric,
    )


@pytest.mark.parametrize("point", POINTS[:20])
def test_distance_and_path_length(point):
    target = np.array([0.3, -0.2])
    for extra in (0.0, 0.7):

        def term(x, y, extra=extra):
            length = np.hypot(target[0] - x, target[1] - y) + extra
            return abs(1.0 - length)

        _close(
            gradients.length_gradient(target[0] - point[0], target[1] - point[1], extra, 1.0),
            _numeric(term, *point),
        )
    _close(
        gradients.length_gradient(target[0] - point[0], target[1] - point[1], 0.0, 1.0),
        _numeric(lambda x, y: distance_value(target[0] - x, target[1] - y, 1.0), *point),
    )


@pytest.mark.parametrize("point", POINTS[:20])
def test_orientation(point):
    theta = float(RNG.uniform(-np.pi, np.pi))
    dx, dy = 1.0 - point[0], 0.5 - point[1]
    angle = wrap_angle(theta - np.arctan2(dy, dx))
    g_x, g_y, g_theta = gradients.orientation_gradient(angle, dx, dy)
    _close((g_x, g_y), _numeric(lambda x, y: orientation_value(theta, 1.0 - x, 0.5 - y), *point))
    numeric_theta = (
        orientation_value(theta + H, dx, dy) - orientation_value(theta - H, dx, dy)
    ) / (2 * H)
    _close(g_theta, numeric_theta)


@pytest.mark.parametrize("coefficient", [0.0, -0.7071, 0.5])
def test_position(coefficient):
    velocity = (0.4, -0.3)
    for point in POINTS[:20]:
        value, *analytic = gradients.position_value_and_gradient(
            -point[0], -point[1], *velocity, coefficient, 0.15
        )
        assert value == position_value(-point[0], -point[1], *velocity, coefficient, 0.15)
        _close(
            analytic,
            _numeric(lambda x, y: position_value(-x, -y, *velocity, coefficient, 0.15), *point),
        )
    still = gradients.position_value_and_gradient(1.0, 0.0, 0.1, 0.0, coefficient, 0.15)
    assert still == (0.0, 0.0, 0.0)


@pytest.mark.parametrize("point", POINTS[:20])
def test_covariance_and_imbalance_of_the_merged_information(point):
    mates = (3.0, 0.4, 1.2)

    def information(x, y):
        return merged_entries(-x, -y, mates, COEFFICIENTS)

    c_x, c_y, i_x, i_y = gradients.covariance_and_imbalance_gradient(
        information(*point),
        gradients.aligned_information_gradient(-point[0], -point[1], COEFFICIENTS),
        2.0,
    )
    _close((c_x, c_y), _numeric(lambda x, y: covariance_value(information(x, y), 2.0), *point))
    _close((i_x, i_y), _numeric(lambda x, y: imbalance_value(information(x, y)), *point))


@pytest.mark.parametrize("form", [0, 1, 2])
def test_avoidance_slopes(form):
    for clearance in np.linspace(0.03, 0.9, 30):
        numeric = (
            avoidance_value(clearance + H, 0.5, form, 0.02)
            - avoidance_value(clearance - H, 0.5, form, 0.02)
        ) / (2 * H)
        _close(gradients.avoidance_slope(clearance, 0.5, form, 0.02), numeric)
    # Below the floor the floored forms are flat.
    assert gradients.avoidance_slope(0.01, 0.5, 1, 0.02) == 0.0
    assert gradients.avoidance_slope(0.01, 0.5, 2, 0.02) == 0.0


def test_effort():
    rng = np.random.default_rng(5)
    for _ in range(20):
        controls, previous = rng.normal(size=(3, 3)), rng.normal(size=3)
        analytic = np.zeros(9)
        gradients.effort_gradient(controls, previous, 1.0, analytic)
        numeric = np.empty(9)
        for j in range(9):
            up, down = controls.copy(), controls.copy()
            up.flat[j] += H
            down.flat[j] -= H
            numeric[j] = (effort_value(up, previous) - effort_value(down, previous)) / (2 * H)
        _close(analytic, numeric)


def test_sign_or_gives_the_fallback_where_there_is_no_sign():
    assert gradients.sign_or(2.5, 7.0) == 1.0
    assert gradients.sign_or(-1e-300, 7.0) == -1.0
    assert gradients.sign_or(0.0, 7.0) == 7.0
    assert np.isnan(gradients.sign_or(np.nan, np.nan))
