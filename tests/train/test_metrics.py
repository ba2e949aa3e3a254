"""The convergence and success definitions of DESIGN.md section 6."""

from __future__ import annotations

import numpy as np
import pytest

from train.metrics import ConvergenceCriteria, EpisodeRecord, spread_error_deg, summarise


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
        record.merged_covariance_det.append(1e-6)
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


def test_criteria_are_validated():
    with pytest.raises(ValueError, match="hold_s"):
        ConvergenceCriteria(hold_s=0.0)
