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
    OBSTACLE_AGGREGATES,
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
    CostParams(obstacle_aggregate="nearest"),
    CostParams(obstacle_aggregate="nearest", avoidance_form="inverse_square"),
    CostParams(obstacle_aggregate="nearest", avoidance_form="repulsive"),
    CostParams(obstacle_aggregate="nearest", target_clearance_m=0.4),
    CostParams(avoidance_form="inverse_square", target_clearance_m=0.4),
    CostParams(target_clearance_m=0.4, target_clearance_gain=2.0, weight_obstacles=250.0),
    CostParams(zone_ramp_m=0.1),
    CostParams(zone_ramp_m=0.05, obstacle_aggregate="nearest", weight_obstacles=250.0),
    CostParams(obstacle_barrier_m=0.3),
    CostParams(obstacle_barrier_m=0.25, obstacle_aggregate="nearest", weight_obstacles=250.0),
]


def _crowded_scene(rng, n_robots):
    """Robots, ball and capsules close together, so protection zones and contacts occur."""
    pose = np.concatenate(
        [rng.uniform(-2, 2, (n_robots, 2)), rng.uniform(-4, 4, (n_robots, 1))], axis=1
    )
    capsules = np.concatenate([rng.uniform(-3, 3, (5, 4)), rng.uniform(0.0, 0.4, (5, 1))], axis=1)
    command, previous = rng.uniform(-1.5, 1.5, (2, n_robots, 3))
    return pose, rng.uniform(-2, 2, 2), rng.uniform(-0.5, 0.5, 2), capsules, command, previous


def _reward_terms(params, scene):
    """The env's reward kernel on ``scene``: the terms, clearances, distances and C."""
    pose, target, target_velocity, capsules, command, previous = scene
    terms = np.empty((len(pose), len(TERM_KEYS)))
    clearance = np.empty((len(pose), len(capsules)))
    distance = np.empty(len(pose))
    c = team_weighted_terms(
        pose,
        target,
        target_velocity,
        capsules,
        command,
        previous,
        RADIUS_M,
        compile_cost(params, NOISE),
        terms,
        clearance,
        distance,
    )
    return terms, clearance, distance, c


def test_the_record_holds_every_parameter_by_name():
    params = CostParams(
        weight_covariance=1.0,
        desired_distance_m=1.3,
        position_coefficient=-0.5,
        avoidance_form="repulsive",
        obstacle_aggregate="nearest",
        protection_zones=False,
        attraction_cut=0.2,
    )
    record = compile_cost(params, NOISE, information_balance=0.7)
    assert record.dtype == COST_RECORD and record.shape == (1,)
    assert not record.flags.writeable
    fields = record[0]
    np.testing.assert_array_equal(fields["weights"], params.weights)
    for field in dataclasses.fields(CostParams):
        if field.name in COST_RECORD.names and field.name not in (
            "avoidance_form",
            "obstacle_aggregate",
        ):
            assert fields[field.name] == getattr(params, field.name), field.name
    assert AVOIDANCE_FORMS[fields["avoidance_form"]] == "repulsive"
    assert OBSTACLE_AGGREGATES[fields["obstacle_aggregate"]] == "nearest"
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
    zones_seen = crowded_seen = 0
    for _ in range(50):
        scene = _crowded_scene(rng, n_robots)
        pose, target = scene[0], scene[1]
        expected, expected_clearance, expected_c = oracles.team_weighted_terms(
            scene, RADIUS_M, params, NOISE
        )
        terms, clearance, distance, c = _reward_terms(params, scene)
        np.testing.assert_allclose(terms, expected, rtol=oracles.RTOL, atol=1e-12)
        np.testing.assert_allclose(clearance, expected_clearance, rtol=oracles.RTOL, atol=1e-14)
        np.testing.assert_array_equal(distance, np.hypot(*(target - pose[:, 0:2]).T))
        assert c == pytest.approx(expected_c, rel=oracles.RTOL)
        zones_seen += int(np.any(expected_clearance < params.obstacle_protection_m))
        near = expected_clearance < params.obstacle_distance_m
        crowded_seen += int(np.any(near.sum(axis=1) >= 2))
    if params.protection_zones:
        assert zones_seen > 0, "the scenes never entered a protection zone"
    # Scenes where "nearest" and "sum" differ: two capsules within D_O of one robot.
    assert crowded_seen > 0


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
    ramp = params.zone_ramp_m
    expected = np.stack(
        [
            oracles.zone_weights(
                params,
                oracles.zone_depth(mate_clearance[i][mate_mask[i]], params.mate_protection_m, ramp),
                oracles.zone_depth(
                    clearance[i][capsule_mask[i]], params.obstacle_protection_m, ramp
                ),
            )
            for i in range(b)
        ]
    )
    np.testing.assert_array_equal(out, expected)
    assert params.protection_zones == bool(np.any(out != params.weights))


def test_a_zone_ramp_grades_the_switch_from_its_edge():
    params = CostParams(zone_ramp_m=0.1)
    edge = params.obstacle_protection_m
    out = np.empty((4, 7))
    clearance = np.array([[edge + 1e-9], [edge - 0.025], [edge - 0.1], [edge - 0.3]])
    switched_weights(
        compile_cost(params, NOISE),
        np.zeros((4, 0, 2)),
        np.zeros((4, 0), dtype=bool),
        clearance,
        np.ones((4, 1), dtype=bool),
        RADIUS_M,
        out,
    )
    factor = out / params.weights
    # Outside: nominal; a quarter in: the smoothstep's 5/32 of the way; the ramp's depth and
    # beyond: full.
    np.testing.assert_array_equal(factor[0], np.ones(7))
    share = 0.25**2 * (3 - 2 * 0.25)
    assert share == 5 / 32
    np.testing.assert_allclose(factor[1, [0, 5]], [1 + share * (0.1 - 1), 1 + share * (10 - 1)])
    np.testing.assert_array_equal(factor[2:, 0], [params.attraction_cut] * 2)
    np.testing.assert_array_equal(factor[2:, 5], [params.repulsion_boost] * 2)
    with pytest.raises(ValueError, match="zone_ramp_m"):
        CostParams(zone_ramp_m=-0.1)


@pytest.mark.parametrize("form", AVOIDANCE_FORMS)
def test_nearest_is_the_sum_with_one_capsule(form):
    rng = np.random.default_rng(3)
    summed, nearest = (
        CostParams(avoidance_form=form, obstacle_aggregate=a) for a in OBSTACLE_AGGREGATES
    )
    for _ in range(30):
        pose, target, velocity, capsules, command, previous = _crowded_scene(rng, 3)
        scene = (pose, target, velocity, capsules[:1], command, previous)
        np.testing.assert_array_equal(
            _reward_terms(nearest, scene)[0], _reward_terms(summed, scene)[0]
        )


@pytest.mark.parametrize("form", ["linear", "repulsive"])
def test_nearest_is_the_sum_with_one_capsule_within_the_obstacle_distance(form):
    # The linear and repulsive forms vanish beyond D_O, so the far capsules add nothing.
    rng = np.random.default_rng(4)
    summed, nearest = (
        CostParams(avoidance_form=form, obstacle_aggregate=a) for a in OBSTACLE_AGGREGATES
    )
    compared = 0
    for _ in range(60):
        scene = _crowded_scene(rng, 1)
        terms, clearance, _, _ = _reward_terms(summed, scene)
        if np.sum(clearance[0] < summed.obstacle_distance_m) != 1:
            continue
        compared += 1
        np.testing.assert_array_equal(_reward_terms(nearest, scene)[0], terms)
    assert compared >= 5


def test_nearest_takes_the_least_clearance_of_a_gap():
    # A robot midway between two posts 1 m apart: each post is 0.25 m from its surface.
    params = CostParams(obstacle_aggregate="nearest")
    capsules = np.array([[-0.75, 0.0, -0.75, 0.0, 0.25], [0.75, 0.0, 0.75, 0.0, 0.25]])
    pose = np.array([[0.0, 0.0, 0.0]])
    scene = (pose, np.array([0.0, 3.0]), np.zeros(2), capsules, np.zeros((1, 3)), np.zeros((1, 3)))
    one = (1.0 - 0.25 / params.obstacle_distance_m) * params.weight_obstacles
    assert _reward_terms(params, scene)[0][0, 5] == pytest.approx(one)
    summed = CostParams()
    assert _reward_terms(summed, scene)[0][0, 5] == pytest.approx(2 * one)


@pytest.mark.parametrize("value", ["max", "Nearest", None])
def test_a_bad_obstacle_aggregate_is_refused_by_name(value):
    with pytest.raises(ValueError, match="CostParams.obstacle_aggregate"):
        CostParams(obstacle_aggregate=value)


def test_the_target_clearance_adds_the_target_to_the_obstacle_term():
    # One robot 0.5 m from the ball, no capsule: its surface is 0.25 m from the ball's centre.
    params = CostParams(target_clearance_m=0.4)
    pose = np.array([[0.0, 0.0, 0.0]])
    scene = (
        pose,
        np.array([0.5, 0.0]),
        np.zeros(2),
        np.zeros((0, 5)),
        np.zeros((1, 3)),
        np.zeros((1, 3)),
    )
    expected = (1.0 - 0.25 / 0.4) * params.weight_obstacles
    assert _reward_terms(params, scene)[0][0, 5] == pytest.approx(expected)
    # None by default (the paper's eq. 1), and none on the ring.
    assert _reward_terms(CostParams(), scene)[0][0, 5] == 0.0
    on_ring = (pose, np.array([1.0, 0.0]), *scene[2:])
    assert _reward_terms(params, on_ring)[0][0, 5] == 0.0
    # The gain scales the target's share alone.
    doubled = CostParams(target_clearance_m=0.4, target_clearance_gain=2.0)
    assert _reward_terms(doubled, scene)[0][0, 5] == pytest.approx(2.0 * expected)


def test_the_target_term_leaves_every_other_term_as_it_was():
    rng = np.random.default_rng(5)
    plain, guarded = CostParams(), CostParams(target_clearance_m=0.4)
    touched = 0
    for _ in range(40):
        scene = _crowded_scene(rng, 3)
        before, after = _reward_terms(plain, scene)[0], _reward_terms(guarded, scene)[0]
        np.testing.assert_array_equal(np.delete(after, 5, axis=1), np.delete(before, 5, axis=1))
        assert np.all(after[:, 5] >= before[:, 5])
        touched += int(np.any(after[:, 5] > before[:, 5]))
    assert touched > 0


@pytest.mark.parametrize("value", [-0.1, float("nan"), "0.4"])
def test_a_bad_target_clearance_is_refused_by_name(value):
    with pytest.raises(ValueError, match="CostParams.target_clearance_m"):
        CostParams(target_clearance_m=value)


@pytest.mark.parametrize("value", [-1.0, float("inf"), "2"])
def test_a_bad_target_clearance_gain_is_refused_by_name(value):
    with pytest.raises(ValueError, match="CostParams.target_clearance_gain"):
        CostParams(target_clearance_m=0.4, target_clearance_gain=value)
