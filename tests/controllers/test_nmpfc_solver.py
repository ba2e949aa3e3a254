"""iRprop- on hand-made objectives: the update rule, bounds, best iterate, warm-start shift."""

from __future__ import annotations

import numpy as np
import pytest

from controllers.nmpfc.solver import RpropSettings, irprop_minus, shift_controls


def _settings(**overrides: float) -> RpropSettings:
    values = dict(
        iterations=30,
        initial_step=0.5,
        step_min=1e-6,
        step_max=1.0,
        eta_plus=1.2,
        eta_minus=0.5,
        fd_step=1e-6,
    )
    values.update(overrides)
    return RpropSettings(**values)  # type: ignore[arg-type]


class Recorder:
    """Objective wrapper that records the points iRprop- stands on (not the perturbations)."""

    def __init__(self, function, n: int) -> None:
        self.function = function
        self.n = n
        self.visited: list[np.ndarray] = []

    def __call__(self, points: np.ndarray) -> np.ndarray:
        per_start = points.reshape(points.shape[0], -1, 2 * self.n + 1, self.n)
        self.visited.append(per_start[:, :, 0].copy())
        return self.function(points)


def test_sign_change_zeroes_the_gradient_and_takes_no_step():
    # f = |x - 0.3| from 0 with a step of half the half range: 0 -> 0.5 overshoots, the sign
    # flips, so iRprop- halves the step and stays put for one iteration, then goes back.
    recorder = Recorder(lambda p: np.abs(p[..., 0] - 0.3), n=1)
    irprop_minus(
        recorder, np.zeros((1, 1, 1)), np.array([-1.0]), np.array([1.0]), _settings(iterations=8)
    )
    path = [float(v[0, 0, 0]) for v in recorder.visited]
    assert path == pytest.approx([0.0, 0.5, 0.5, 0.25, 0.25, 0.375, 0.375, 0.3125])


def test_steps_grow_by_eta_plus_up_to_step_max():
    recorder = Recorder(lambda p: -p[..., 0], n=1)
    irprop_minus(
        recorder,
        np.full((1, 1, 1), -10.0),
        np.array([-10.0]),
        np.array([10.0]),
        _settings(iterations=6, initial_step=0.01, step_max=0.0144),
    )
    steps = np.diff([float(v[0, 0, 0]) for v in recorder.visited])
    # Half range 10: steps 0.1, 0.12, then capped at 0.144.
    np.testing.assert_allclose(steps, [0.1, 0.12, 0.144, 0.144, 0.144])


def test_converges_to_a_quadratic_minimum_inside_and_on_the_bounds():
    centres = np.array([[0.2, -0.4, 0.1], [3.0, -3.0, 0.5]])
    lower, upper = np.full(3, -1.0), np.full(3, 1.0)

    def quadratic(points: np.ndarray) -> np.ndarray:
        return np.sum((points - centres[:, None]) ** 2, axis=-1)

    result = irprop_minus(quadratic, np.zeros((2, 1, 3)), lower, upper, _settings(iterations=60))
    np.testing.assert_allclose(result.x[0], centres[0], atol=1e-3)
    np.testing.assert_allclose(result.x[1], [1.0, -1.0, 0.5], atol=1e-3)
    assert np.all(result.x >= lower) and np.all(result.x <= upper)
    assert result.iterations == 60


def test_every_evaluated_point_is_inside_the_box():
    recorder = Recorder(lambda p: np.sum(p * p, axis=-1) - 4.0 * p[..., 0], n=2)
    lower, upper = np.array([-1.0, -0.5]), np.array([1.0, 0.5])
    starts = np.array([[[5.0, -5.0], [0.0, 0.0]]])
    result = irprop_minus(recorder, starts, lower, upper, _settings(iterations=20))
    visited = np.concatenate([v.reshape(-1, 2) for v in recorder.visited])
    assert np.all(visited >= lower) and np.all(visited <= upper)
    np.testing.assert_allclose(result.x[0], [1.0, 0.0], atol=1e-3)


def test_keeps_the_best_iterate_not_the_last():
    # A narrow notch at 0.05: the first step leaves it for good, down the slope to x = 1.
    def notched(points: np.ndarray) -> np.ndarray:
        x = points[..., 0]
        return np.where(np.abs(x - 0.05) < 0.01, -10.0 - x, -x)

    starts = np.full((1, 1, 1), 0.05)
    result = irprop_minus(
        notched, starts, np.array([-1.0]), np.array([1.0]), _settings(iterations=5)
    )
    assert result.value[0] == pytest.approx(-10.05)
    assert result.x[0, 0] == pytest.approx(0.05)


def test_best_start_wins():
    # Two basins near x = +-0.5, the left one deeper: the second start sits in it.
    def two_wells(points: np.ndarray) -> np.ndarray:
        x = points[..., 0]
        return (x * x - 0.25) ** 2 + 0.1 * x

    starts = np.array([[[0.6], [-0.6]]])
    result = irprop_minus(
        two_wells,
        starts,
        np.array([-1.0]),
        np.array([1.0]),
        _settings(iterations=30, initial_step=0.05),
    )
    assert -0.6 < result.x[0, 0] < -0.45


def test_only_the_best_start_continues_after_all_starts_iterations():
    # f = (x - 0.5)^2 from -0.9 and 0.2 with steps of 0.1, then 0.12: after two calls the
    # second start (at 0.3) is the better one and goes on alone, to 0.42.
    recorder = Recorder(lambda p: (p[..., 0] - 0.5) ** 2, n=1)
    irprop_minus(
        recorder,
        np.array([[[-0.9], [0.2]]]),
        np.array([-1.0]),
        np.array([1.0]),
        _settings(iterations=5, initial_step=0.1, all_starts_iterations=2),
    )
    assert [v.shape[1] for v in recorder.visited] == [2, 2, 1, 1, 1]
    np.testing.assert_allclose(recorder.visited[1][0, :, 0], [-0.8, 0.3])
    assert recorder.visited[2][0, 0, 0] == pytest.approx(0.42)


def test_shift_controls_drops_the_first_and_repeats_the_last():
    controls = np.arange(12.0).reshape(2, 2, 3)
    shifted = shift_controls(controls)
    np.testing.assert_array_equal(shifted[:, 0], controls[:, 1])
    np.testing.assert_array_equal(shifted[:, 1], controls[:, 1])
    three = np.arange(9.0).reshape(3, 3)
    np.testing.assert_array_equal(shift_controls(three), three[[1, 2, 2]])
