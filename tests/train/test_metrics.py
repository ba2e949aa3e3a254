"""The convergence and success definitions of DESIGN.md section 6."""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest
from scipy.optimize import minimize

from envs.sensing import NoiseModel
from tests import oracles
from train.metrics import (
    ConvergenceCriteria,
    EpisodeRecord,
    aggregate,
    covariance_efficiency,
    spread_error_deg,
    summarise,
)

NOISE = NoiseModel()


def _merged_det(distance, bearing, noise=NOISE):
    """det of (sum_i Sigma_i^-1)^-1 from the noise model's own covariance matrices."""
    observers = np.stack([distance * np.cos(bearing), distance * np.sin(bearing)], axis=1)
    covariance = oracles.observation_covariance(observers, np.zeros(2), noise)
    information = np.linalg.inv(covariance).sum(axis=0)
    return 1.0 / np.linalg.det(information)


def _brute_force_best_det(distance, rng):
    """Smallest merged det over bearings: a grid (N <= 3) or many random starts polished by
    Nelder-Mead, the first robot's bearing fixed (a rotation changes nothing)."""
    n = len(distance)
    if n == 1:
        return _merged_det(distance, np.zeros(1))

    def det_of(free):
        return _merged_det(distance, np.concatenate([[0.0], free]))

    if n <= 3:
        axis = np.linspace(0.0, np.pi, 181)
        grid = np.stack(np.meshgrid(*[axis] * (n - 1), indexing="ij"), axis=-1).reshape(-1, n - 1)
        starts = grid[np.argsort([det_of(g) for g in grid])[:5]]
    else:
        starts = rng.uniform(0.0, np.pi, size=(200, n - 1))
        starts = starts[np.argsort([det_of(g) for g in starts])[:10]]
    best = min(
        minimize(det_of, s, method="Nelder-Mead", options={"xatol": 1e-10, "fatol": 1e-20}).fun
        for s in starts
    )
    return float(best)


@pytest.mark.parametrize("n", range(1, 9))
def test_efficiency_is_best_det_over_det_against_a_brute_force_search(n):
    rng = np.random.default_rng(n)
    cases = [np.full(n, 1.0), rng.uniform(0.6, 2.5, n)]
    if n >= 2:
        # One robot far nearer than the rest: its information cannot be balanced out.
        cases.append(np.array([0.3] + [3.0] * (n - 1)))
    for distance in cases:
        best = _brute_force_best_det(distance, rng)
        for _ in range(3):
            bearing = rng.uniform(-np.pi, np.pi, n)
            expected = best / _merged_det(distance, bearing)
            assert covariance_efficiency(distance, bearing, NOISE) == pytest.approx(
                expected, rel=1e-6
            )


def test_every_balanced_layout_is_optimal_not_only_the_even_spread():
    at_ring = np.ones(4)
    # Robots 90 degrees apart on the ring: lines of sight at 0, 90, 0, 90 degrees.
    ring = np.radians([0.0, 90.0, 180.0, 270.0])
    even = np.radians([0.0, 45.0, 90.0, 135.0])
    assert covariance_efficiency(at_ring, ring, NOISE) == pytest.approx(1.0)
    assert covariance_efficiency(at_ring, even, NOISE) == pytest.approx(1.0)
    assert spread_error_deg(ring) == pytest.approx(45.0)
    # Two robots on one line of sight gather what one robot does at half the distance's noise:
    # 4 p q / (p + q)^2, with sr = 0.06 m and st = 0.03 m at 1 m, is 0.64.
    assert covariance_efficiency(np.ones(2), np.radians([0.0, 180.0]), NOISE) == pytest.approx(0.64)


def test_perpendicular_pair_is_the_ideal_spread():
    assert spread_error_deg(np.radians([0.0, 90.0])) == pytest.approx(0.0)
    # Opposite bearings are the same line of sight: the worst spread for two robots.
    assert spread_error_deg(np.radians([0.0, 180.0])) == pytest.approx(90.0)
    assert spread_error_deg(np.radians([10.0, 110.0])) == pytest.approx(10.0)


def test_three_robots_ideal_is_sixty_degrees_between_lines():
    assert spread_error_deg(np.radians([0.0, 60.0, 120.0])) == pytest.approx(0.0, abs=1e-9)
    assert spread_error_deg(np.radians([0.0, 120.0, 240.0])) == pytest.approx(0.0, abs=1e-9)
    assert spread_error_deg(np.radians([0.0])) == 0.0


def _record(distances, bearings_deg, contacts=None, period=0.1):
    steps = len(distances)
    record = EpisodeRecord(scenario="hand", seed=0, period_s=period)
    for k in range(steps):
        record.distance_m.append(np.asarray(distances[k], dtype=float))
        record.bearing_rad.append(np.radians(bearings_deg[k]))
        record.contacts.append(np.zeros((2, 3), int) if contacts is None else contacts[k])
        record.visible.append(np.array([True, False]))
        record.cov_efficiency.append(
            covariance_efficiency(record.distance_m[-1], record.bearing_rad[-1], NOISE)
        )
        record.merged_covariance_det.append(1e-6)
        record.robot_xy.append(np.zeros((2, 2)))
        record.actions.append(np.zeros((2, 3)))
        record.mate_clearance_m.append(1.0)
        record.obstacle_clearance_m.append(0.5)
    return record


def test_convergence_needs_the_hold_time():
    criteria = ConvergenceCriteria(hold_s=1.0)
    far = [[2.0, 2.0]] * 5
    near = [[1.05, 0.95]] * 10
    record = _record(far + near, [[0.0, 90.0]] * 15)
    summary = summarise(record, 1.0, criteria)
    assert summary.converged and summary.success
    assert summary.time_to_converge_s == pytest.approx(0.5)
    assert summary.distance_error_m == pytest.approx(0.05)
    short = _record(far + near[:9], [[0.0, 90.0]] * 14)
    assert not summarise(short, 1.0, criteria).converged


def test_bad_spread_or_a_contact_is_not_success():
    near = [[1.0, 1.0]] * 20
    assert not summarise(_record(near, [[0.0, 180.0]] * 20), 1.0, ConvergenceCriteria()).converged
    contacts = [np.zeros((2, 3), int) for _ in range(20)]
    contacts[3][0, 1] = 1
    summary = summarise(_record(near, [[0.0, 90.0]] * 20, contacts), 1.0, ConvergenceCriteria())
    assert summary.converged and not summary.success
    assert summary.contacts == {"robot_obstacle": 0, "robot_robot": 1, "robot_target": 0}
    assert summary.missed == "contact"


def test_a_failure_names_the_criterion_it_missed():
    near, far = [[1.0, 1.0]] * 20, [[2.0, 1.0]] * 20
    assert summarise(_record(near, [[0.0, 180.0]] * 20), 1.0, ConvergenceCriteria()).missed == (
        "efficiency"
    )
    assert summarise(_record(far, [[0.0, 90.0]] * 20), 1.0, ConvergenceCriteria()).missed == (
        "distance"
    )
    # Each condition holds 1 s on its own, never both at once.
    alternating = _record(near[:10] + far[:10], [[0.0, 180.0]] * 10 + [[0.0, 90.0]] * 10)
    assert summarise(alternating, 1.0, ConvergenceCriteria()).missed == "hold"
    assert summarise(_record(near, [[0.0, 90.0]] * 20), 1.0, ConvergenceCriteria()).missed is None


def test_the_final_window_share_and_the_motion_at_rest():
    near = [[1.0, 1.0]] * 20
    bearings = [[0.0, 90.0]] * 15 + [[0.0, 180.0]] * 5
    record = _record(near, bearings)
    # Robot 0 drives 0.1 m per step in the last half; robot 1 stands still.
    for k in range(10, 20):
        record.robot_xy[k] = np.array([[0.1 * k, 0.0], [0.0, 0.0]])
    record.actions = [np.array([[(-1.0) ** k, 0.0, 0.0], [0.0] * 3]) for k in range(20)]
    summary = summarise(record, 1.0, ConvergenceCriteria(hold_s=1.0, final_window_s=1.0))
    assert summary.final_window_share == pytest.approx(0.5)
    assert summary.path_at_rest_m == pytest.approx(0.9)
    # One component of six swings by +-1: std 1, mean over robots and components 1/6.
    assert summary.command_std_at_rest == pytest.approx(1.0 / 6.0)
    assert summary.cov_efficiency_min_converged == pytest.approx(0.64)
    result = aggregate([summary], [1e-3])
    assert result["cov_efficiency"]["min"] == summary.cov_efficiency_min_converged
    assert result["path_at_rest_m"]["max"] == pytest.approx(0.9)
    assert result["path_at_rest_m"]["episodes_over_goal"] == 1  # 0.9 m against 0.5
    still = replace(summary, path_at_rest_m=0.5, seed=summary.seed + 1)
    both = aggregate([summary, still], [1e-3])["path_at_rest_m"]
    assert both["episodes_over_goal"] == 1
    # The episode over the goal is named by its seed, with its path; the one at 0.5 m is not.
    assert both["over_goal"] == {str(summary.seed): pytest.approx(0.9)}
    assert result["missed"] == {}


def test_criteria_are_validated():
    with pytest.raises(ValueError, match="hold_s"):
        ConvergenceCriteria(hold_s=0.0)
    with pytest.raises(ValueError, match="min_efficiency"):
        ConvergenceCriteria(min_efficiency=1.5)
