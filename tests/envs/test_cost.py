"""envs.cost: the compiled record, the stage kernel and the env's reward against the numpy
references of tests/oracles.py."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from envs import NoiseModel
from envs.cost import (
    AVOIDANCE_FORMS,
    COST_RECORD,
    TERM_KEYS,
    CostParams,
    compile_cost,
    switched_weights,
    team_weighted_terms,
)
from tests import oracles

NOISE = NoiseModel()
RADIUS_M = 0.25
PARAM_SETS = [
    CostParams(),
    CostParams(protection_zones=False),
    CostParams(avoidance_form="inverse_square"),
    CostParams(avoidance_form="repulsive", position_coefficient=-0.7071),
]


def _crowded_scene(rng, n_robots):
    """Robots, ball and capsules close together, so protection zones and contacts occur."""
    pose = np.concatenate(
        [rng.uniform(-2, 2, (n_robots, 2)), rng.uniform(-4, 4, (n_robots, 1))], axis=1
    )
    capsules = np.concatenate([rng.uniform(-3, 3, (5, 4)), rng.uniform(0.0, 0.4, (5, 1))], axis=1)
    command, previous = rng.uniform(-1.5, 1.5, (2, n_robots, 3))
    return pose, rng.uniform(-2, 2, 2), rng.uniform(-0.5, 0.5, 2), capsules, command, previous


def test_the_record_holds_every_parameter_by_name():
    params = CostParams(
        weight_covariance=1.0,
        desired_distance_m=1.3,
        position_coefficient=-0.5,
        avoidance_form="repulsive",
        protection_zones=False,
        attraction_cut=0.2,
    )
    record = compile_cost(params, NOISE, information_balance=0.7)
    assert record.dtype == COST_RECORD and record.shape == (1,)
    assert not record.flags.writeable
    fields = record[0]
    np.testing.assert_array_equal(fields["weights"], params.weights)
    for field in dataclasses.fields(CostParams):
        if field.name in COST_RECORD.names and field.name != "avoidance_form":
            assert fields[field.name] == getattr(params, field.name), field.name
    assert AVOIDANCE_FORMS[fields["avoidance_form"]] == "repulsive"
    assert fields["single_robot_determinant"] == NOISE.single_robot_determinant(1.3)
    np.testing.assert_array_equal(fields["noise_coefficients"], NOISE.coefficients)
    assert fields["information_balance"] == 0.7


def test_every_cost_parameter_reaches_the_record():
    # weight_* fields travel as the weights vector; every other field under its own name.
    names = {f.name for f in dataclasses.fields(CostParams)}
    missing = {n for n in names if not n.startswith("weight_")} - set(COST_RECORD.names)
    assert not missing


@pytest.mark.parametrize("kappa", [-0.1, float("nan"), True])
def test_a_bad_information_balance_is_refused_by_name(kappa):
    with pytest.raises(ValueError, match="information_balance"):
        compile_cost(CostParams(), NOISE, information_balance=kappa)


@pytest.mark.parametrize("params", PARAM_SETS)
@pytest.mark.parametrize("n_robots", [1, 2, 3, 8])
def test_the_reward_kernel_equals_the_design_term_by_term(params, n_robots):
    rng = np.random.default_rng(n_robots)
    record = compile_cost(params, NOISE)
    zones_seen = 0
    for _ in range(50):
        scene = _crowded_scene(rng, n_robots)
        pose, target, target_velocity, capsules, command, previous = scene
        expected, expected_clearance, expected_c = oracles.team_weighted_terms(
            scene, RADIUS_M, params, NOISE
        )
        terms = np.empty((n_robots, len(TERM_KEYS)))
        clearance = np.empty((n_robots, len(capsules)))
        distance = np.empty(n_robots)
        c = team_weighted_terms(
            pose,
            target,
            target_velocity,
            capsules,
            command,
            previous,
            RADIUS_M,
            record,
            terms,
            clearance,
            distance,
        )
        np.testing.assert_allclose(terms, expected, rtol=oracles.RTOL, atol=1e-12)
        np.testing.assert_allclose(clearance, expected_clearance, rtol=oracles.RTOL, atol=1e-14)
        np.testing.assert_array_equal(distance, np.hypot(*(target - pose[:, 0:2]).T))
        assert c == pytest.approx(expected_c, rel=oracles.RTOL)
        zones_seen += int(np.any(expected_clearance < params.obstacle_protection_m))
    if params.protection_zones:
        assert zones_seen > 0, "the scenes never entered a protection zone"


@pytest.mark.parametrize("params", PARAM_SETS)
def test_the_expert_weights_switch_as_the_design_says(params):
    rng = np.random.default_rng(1)
    b, m, k = 200, 3, 4
    mates = rng.uniform(-1.2, 1.2, (b, m, 2))
    mate_mask = rng.random((b, m)) < 0.7
    clearance = rng.uniform(-0.1, 1.0, (b, k))
    capsule_mask = rng.random((b, k)) < 0.7
    out = np.empty((b, 7))
    switched_weights(
        compile_cost(params, NOISE), mates, mate_mask, clearance, capsule_mask, RADIUS_M, out
    )
    mate_clearance = np.linalg.norm(mates, axis=-1) - 2 * RADIUS_M
    mate_in = np.any(mate_mask & (mate_clearance < params.mate_protection_m), axis=1)
    obstacle_in = np.any(capsule_mask & (clearance < params.obstacle_protection_m), axis=1)
    expected = np.stack(
        [oracles.zone_weights(params, a, o) for a, o in zip(mate_in, obstacle_in, strict=True)]
    )
    np.testing.assert_array_equal(out, expected)
    assert params.protection_zones == bool(np.any(out != params.weights))
