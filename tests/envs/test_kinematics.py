"""envs/kinematics.py: the omni platform's kinematics, saturation and action mapping."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from hypothesis.extra.numpy import arrays

from envs.kinematics import OmniModel, RolloutConstants, RolloutPlan, integrate, integrate_tangents
from tests import oracles

MODEL = OmniModel()
commands = arrays(np.float64, 3, elements=st.floats(-5.0, 5.0, allow_nan=False))
actions = arrays(np.float64, 3, elements=st.floats(-1.0, 1.0, allow_nan=False))


def test_wheel_speeds_follow_the_rim_speed_formula():
    v, vn, w = 0.7, -0.4, 1.3
    expected = [
        -np.sin(a) * v + np.cos(a) * vn + MODEL.wheel_base_m * w for a in MODEL.wheel_angles_rad
    ]
    assert np.allclose(MODEL.wheel_speeds(np.array([v, vn, w])), expected)


@given(commands)
def test_forward_and_inverse_kinematics_are_inverses(command):
    back = MODEL.command_from_wheels(MODEL.wheel_speeds(command))
    assert np.allclose(back, command, atol=1e-12)


@settings(max_examples=300)
@given(commands)
def test_saturation_keeps_the_box_the_wheel_limit_and_the_direction(command):
    saturated = MODEL.saturate(command)
    assert np.all(saturated >= MODEL.lower - 1e-12) and np.all(saturated <= MODEL.upper + 1e-12)
    assert np.max(np.abs(MODEL.wheel_speeds(saturated))) <= MODEL.max_wheel_speed_mps + 1e-9
    boxed = np.clip(command, MODEL.lower, MODEL.upper)
    # Scaled down, never turned: parallel to the boxed command, with a factor in [0, 1].
    norm = np.linalg.norm(boxed)
    if norm > 1e-9:
        factor = float(saturated @ boxed) / norm**2
        assert -1e-12 <= factor <= 1.0 + 1e-12
        assert np.allclose(saturated, factor * boxed, atol=1e-9)
    assert np.allclose(MODEL.saturate(saturated), saturated, atol=1e-12)


def test_a_feasible_command_is_left_alone():
    command = np.array([0.3, -0.2, 0.5])
    assert np.array_equal(MODEL.saturate(command), command)


def test_saturation_equals_the_numpy_reference():
    rng = np.random.default_rng(1)
    rows = rng.uniform(-4, 4, (64, 3))
    expected = oracles.saturate(MODEL, rows)
    np.testing.assert_allclose(MODEL.saturate_rows(rows), expected, rtol=oracles.RTOL, atol=1e-15)
    np.testing.assert_array_equal(
        MODEL.saturate(rows.reshape(4, 16, 3)), MODEL.saturate_rows(rows).reshape(4, 16, 3)
    )


def test_integrate_equals_the_numpy_rollout():
    rng = np.random.default_rng(2)
    plan = RolloutPlan.build(MODEL, 7, 2, 0.04, 4)
    constants = RolloutConstants.build(plan, MODEL)
    for _ in range(20):
        pose = rng.uniform(-3, 3, 3)
        body = rng.uniform(-1, 1, 3)
        controls = rng.uniform(-2, 2, (2, 3))
        poses, velocities = np.empty((7, 3)), np.empty((7, 3))
        integrate(pose, body, controls, constants, poses, velocities)
        expected_poses, expected_velocities = oracles.rollout(plan, MODEL, pose, body, controls)
        np.testing.assert_allclose(poses, expected_poses, rtol=oracles.RTOL, atol=1e-13)
        np.testing.assert_allclose(velocities, expected_velocities, rtol=oracles.RTOL, atol=1e-13)


@given(actions)
def test_actions_map_linearly_onto_the_command_box(action):
    command = MODEL.action_to_command(action)
    assert np.allclose(MODEL.command_to_action(command), action, atol=1e-12)
    assert np.array_equal(MODEL.action_to_command(-np.ones(3)), MODEL.lower)
    assert np.array_equal(MODEL.action_to_command(np.ones(3)), MODEL.upper)


def test_action_rows_zero_the_rows_not_kept():
    rng = np.random.default_rng(2)
    rows = rng.uniform(-1, 1, (5, 3))
    keep = np.array([True, False, True, True, False])
    out = MODEL.action_rows_to_command(rows, keep)
    assert np.array_equal(out[keep], MODEL.action_to_command(rows[keep]))
    assert not out[~keep].any()


@pytest.mark.parametrize(
    "field, value",
    [
        ("wheel_base_m", 0.0),
        ("max_wheel_speed_mps", float("nan")),
        ("lag_tau_s", -1.0),
        ("control_lower", (2.0, 0.0, 0.0)),
        ("wheel_angles_rad", (0.0, 0.0, 0.0)),
    ],
)
def test_a_bad_model_is_refused_by_name(field, value):
    with pytest.raises(ValueError, match=f"OmniModel.{field}"):
        OmniModel(**{field: value})


def test_integrate_tangents_are_the_rollouts_derivatives():
    """Forward mode against central differences of :func:`integrate`, with commands inside the
    box, beyond the wheel limit (the scale is active) and clipped by the box (no derivative)."""
    rng = np.random.default_rng(3)
    plan = RolloutPlan.build(MODEL, 7, 2, 0.04, 4)
    constants = RolloutConstants.build(plan, MODEL)
    h = 1e-7
    saturated = 0
    for trial in range(30):
        pose = rng.uniform(-3, 3, 3)
        body = rng.uniform(-1, 1, 3)
        spread = (0.5, 1.4, 2.5)[trial % 3]
        controls = rng.uniform(-spread, spread, (2, 3)) * np.array([1.0, 1.0, 2.0])
        saturated += int(np.abs(MODEL.wheel_speeds(MODEL.saturate(controls))).max() > 1.79)
        poses, tangents = np.empty((7, 3)), np.empty((7, 3, 6))
        integrate_tangents(pose, body, controls, constants, poses, tangents, np.empty((10, 6)))
        reference, velocities = np.empty((7, 3)), np.empty((7, 3))
        integrate(pose, body, controls, constants, reference, velocities)
        np.testing.assert_array_equal(poses, reference)
        for j in range(6):
            up, down = controls.copy(), controls.copy()
            up.flat[j] += h
            down.flat[j] -= h
            plus, minus = np.empty((7, 3)), np.empty((7, 3))
            integrate(pose, body, up, constants, plus, velocities)
            integrate(pose, body, down, constants, minus, velocities)
            np.testing.assert_allclose(tangents[:, :, j], (plus - minus) / (2 * h), atol=1e-6)
    assert saturated >= 5, "the wheel scale must be exercised"
