"""iRprop- on hand-made objectives: the update rule, bounds, best iterate, warm-start shift."""

from __future__ import annotations

import numpy as np
import pytest

from controllers.nmpfc.solver import (
    RpropSettings,
    clip_into,
    from_sheared,
    irprop_minus,
    shift_controls,
    to_sheared,
)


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


def _crease(points: np.ndarray) -> np.ndarray:
    """A valley along x1 = -x0, falling towards x0 = 0.8: a crease across both variables."""
    return 10.0 * np.abs(points[..., 1] + points[..., 0]) + (points[..., 0] - 0.8) ** 2


def test_a_sheared_search_follows_a_crease_that_stalls_the_plain_one():
    lower, upper = np.array([-1.0, -2.0]), np.array([1.0, 2.0])
    settings = _settings(iterations=40, initial_step=0.1)
    plain = irprop_minus(_crease, np.zeros((1, 1, 2)), lower, upper, settings)
    # One variable at a time, each step leaves the crease: the search zigzags along it and
    # gets a fifth of the way in 40 iterations.
    assert plain.x[0, 0] < 0.2
    shear = np.array([0.0, 1.0])  # z1 = x1 + x0, the crease is z1 = 0
    sheared = irprop_minus(
        lambda z: _crease(from_sheared(z, shear)),
        np.zeros((1, 1, 2)),
        lower,
        upper,
        settings,
        shear,
    )
    x = from_sheared(sheared.x, shear)[0]
    assert x == pytest.approx([0.8, -0.8], abs=1e-3)
    assert sheared.value[0] < 1e-3 < plain.value[0]


def test_every_evaluated_point_lies_in_the_sheared_box():
    lower, upper = np.array([-1.0, -1.0]), np.array([1.0, 1.0])
    shear = np.array([0.0, 0.5])
    recorder = Recorder(lambda z: -from_sheared(z, shear).sum(axis=-1), n=2)
    rng = np.random.default_rng(3)
    starts = to_sheared(rng.uniform(-3.0, 3.0, size=(4, 2, 2)), shear)
    irprop_minus(recorder, starts, lower, upper, _settings(iterations=25), shear)
    z = np.concatenate([v.reshape(-1, 2) for v in recorder.visited])
    x = from_sheared(z, shear)
    assert np.all(x >= lower - 1e-12) and np.all(x <= upper + 1e-12)
    # The search ends at the corner (1, 1) of the plain box, reached through the sheared one.
    assert x[-8:].max(axis=0) == pytest.approx([1.0, 1.0])


def test_sheared_coordinates_map_back_and_clip_into_the_sheared_box():
    shear = np.array([0.0, 0.0, 1.0, 0.0, 0.0, 0.5])
    rng = np.random.default_rng(5)
    x = rng.uniform(-1.2, 1.2, size=(40, 6))
    np.testing.assert_allclose(from_sheared(to_sheared(x, shear), shear), x, atol=1e-15)
    box = _settings().box(np.full(6, -1.0), np.full(6, 1.0), shear)
    clipped = from_sheared(clip_into(to_sheared(x, shear), box), shear)
    assert np.all(np.abs(clipped) <= 1.0 + 1e-15)
    inside = np.all(np.abs(x) <= 1.0, axis=1)
    assert inside.any() and not inside.all()
    np.testing.assert_allclose(clipped[inside], x[inside], atol=1e-15)
    np.testing.assert_array_equal(box.shear, shear)


@pytest.mark.parametrize(
    "shear",
    [np.array([1.0, 0.0]), np.array([0.0, np.nan]), np.array([0.0]), np.array([0.0, 1.0, 1.0])],
)
def test_a_bad_shear_is_refused(shear):
    n = max(shear.size, 2) if shear.size != 1 else 2
    with pytest.raises(ValueError, match="RpropBox.shear"):
        _settings().box(np.full(n, -1.0), np.full(n, 1.0), shear)
