"""envs/geometry.py against brute-force and closed-form references."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from envs.geometry import (
    capsule_clearance,
    inverse_2x2,
    point_capsule_clearance,
    polygon_edges_as_capsules,
    rotation_matrices,
    wrap_angle,
)

coordinate = st.floats(-5.0, 5.0, allow_nan=False)
radius = st.floats(0.0, 1.0, allow_nan=False)


def _sampled_clearance(x, y, capsule, point_radius, samples=20_001):
    """Distance to a dense sampling of the segment, minus both radii: an upper bound on the
    exact clearance, within the sampling step of it."""
    t = np.linspace(0.0, 1.0, samples)
    a, b = np.asarray(capsule[0:2]), np.asarray(capsule[2:4])
    along = a[None] + t[:, None] * (b - a)[None]
    return float(np.min(np.hypot(along[:, 0] - x, along[:, 1] - y))) - capsule[4] - point_radius


@settings(max_examples=200, deadline=None)
@given(coordinate, coordinate, coordinate, coordinate, coordinate, coordinate, radius, radius)
def test_clearance_is_the_distance_to_the_segment_minus_both_radii(
    x, y, ax, ay, bx, by, capsule_radius, point_radius
):
    capsule = np.array([ax, ay, bx, by, capsule_radius])
    exact = point_capsule_clearance(x, y, capsule, point_radius)
    sampled = _sampled_clearance(x, y, capsule, point_radius)
    step = math.hypot(bx - ax, by - ay) / 20_000
    assert exact <= sampled + 1e-12
    assert sampled - exact <= step / 2 + 1e-9


def test_a_degenerate_capsule_is_a_disc():
    disc = np.array([1.0, 2.0, 1.0, 2.0, 0.3])
    assert point_capsule_clearance(4.0, 6.0, disc, 0.25) == pytest.approx(5.0 - 0.3 - 0.25)


def test_overlap_is_negative():
    wall = np.array([-1.0, 0.0, 1.0, 0.0, 0.05])
    assert point_capsule_clearance(0.2, 0.1, wall, 0.25) == pytest.approx(0.1 - 0.3)


def test_capsule_clearance_broadcasts_points_against_capsules():
    rng = np.random.default_rng(0)
    points = rng.uniform(-3, 3, (4, 6, 2))
    capsules = np.concatenate([rng.uniform(-3, 3, (7, 4)), rng.uniform(0, 0.5, (7, 1))], axis=1)
    out = capsule_clearance(points, capsules, 0.25)
    assert out.shape == (4, 6, 7)
    for i, j, k in [(0, 0, 0), (3, 5, 6), (2, 1, 4)]:
        assert out[i, j, k] == point_capsule_clearance(*points[i, j], capsules[k], 0.25)


def test_polygon_edges_close_the_polygon():
    square = np.array([[0.0, 0.0], [1.0, 0.0], [1.0, 1.0], [0.0, 1.0]])
    edges = polygon_edges_as_capsules(square)
    assert edges.shape == (4, 5)
    assert np.array_equal(edges[:, 2:4], np.roll(square, -1, axis=0))
    assert np.array_equal(edges[-1, 2:4], square[0]) and not edges[:, 4].any()


@given(st.floats(-20.0, 20.0, allow_nan=False))
def test_rotation_matrices_are_rotations_by_the_angle(angle):
    rotation = rotation_matrices(np.array([angle]))[0]
    assert np.allclose(rotation @ rotation.T, np.eye(2), atol=1e-12)
    assert np.linalg.det(rotation) == pytest.approx(1.0)
    assert np.allclose(rotation @ [1.0, 0.0], [math.cos(angle), math.sin(angle)])


@given(st.floats(-1e4, 1e4, allow_nan=False))
def test_wrapped_angles_lie_in_a_half_open_turn_and_keep_their_direction(angle):
    wrapped = float(wrap_angle(angle))
    assert -math.pi <= wrapped < math.pi
    assert math.cos(wrapped) == pytest.approx(math.cos(angle), abs=1e-9)
    assert math.sin(wrapped) == pytest.approx(math.sin(angle), abs=1e-9)


def test_wrapping_pi_gives_minus_pi():
    assert float(wrap_angle(math.pi)) == -math.pi


def test_inverse_2x2_matches_numpy():
    rng = np.random.default_rng(3)
    matrices = rng.normal(size=(50, 2, 2)) + 3 * np.eye(2)
    assert np.allclose(inverse_2x2(matrices), np.linalg.inv(matrices), rtol=1e-12, atol=1e-14)
