"""controllers/nmpfc/gradient.py: the analytic gradient of the objective, and the solve on it."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from controllers import NMPFC, NMPFCConfig
from envs.config import EnvConfig
from envs.layout import ObservationLayout
from envs.plant import Plant
from envs.scenarios import get_scenario

PLANT = Plant.of(EnvConfig(), get_scenario("paper_wall"))
H = 1e-7


def _scene_and_controls(controller: NMPFC, observations, seed: int):
    scene = controller.predictor.decode(observations)
    pruned, weights = controller._weighted_scene(scene, None)
    rng = np.random.default_rng(seed)
    nc = controller.config.control_horizon
    controls = rng.uniform(
        0.9 * controller._lower, 0.9 * controller._upper, (scene.size, 6, nc * 3)
    )
    return pruned, weights, controls.reshape(scene.size, 6, nc, 3)


def _corridor_observations(make_observation, count: int, seed: int):
    """Robots in a corridor 1.2 m wide between its walls' axes: both walls within D_O."""
    rng = np.random.default_rng(seed)
    walls = [(-3.0, y, 3.0, y, 0.05) for y in (-0.6, 0.6)]
    return np.stack(
        [
            make_observation(
                position=(0.0, float(rng.uniform(-0.1, 0.1))),
                heading=float(rng.uniform(-np.pi, np.pi)),
                velocity=(*rng.normal(0.0, 0.3, 2), float(rng.normal(0.0, 0.5))),
                target=(float(rng.uniform(1.5, 3.0)), float(rng.uniform(-0.3, 0.3))),
                capsules=walls,
            )
            for _ in range(count)
        ]
    )


def _near_target_observations(make_observation, count: int, seed: int):
    """Robots 0.4-0.9 m from a moving target, in the corridor: the target's share of Ob."""
    rng = np.random.default_rng(seed)
    walls = [(-3.0, y, 3.0, y, 0.05) for y in (-0.6, 0.6)]
    return np.stack(
        [
            make_observation(
                heading=float(rng.uniform(-np.pi, np.pi)),
                velocity=(*rng.normal(0.0, 0.5, 2), float(rng.normal(0.0, 0.5))),
                target=(float(rng.choice([-1.0, 1.0]) * rng.uniform(0.4, 0.9)), 0.0),
                target_velocity=(float(rng.normal(0.0, 0.5)), 0.0),
                capsules=walls,
            )
            for _ in range(count)
        ]
    )


@pytest.mark.parametrize(
    ("distance_path", "options"),
    [
        ("geodesic", {}),
        ("detour", {}),
        ("straight", {}),
        ("geodesic", {"obstacle_aggregate": "nearest"}),
        ("geodesic", {"obstacle_aggregate": "nearest", "target_clearance_m": 0.4}),
        ("straight", {"target_clearance_m": 0.4}),
        (
            "geodesic",
            {
                "obstacle_aggregate": "nearest",
                "target_clearance_m": 0.4,
                "target_clearance_gain": 2.0,
            },
        ),
        ("geodesic", {"obstacle_aggregate": "nearest", "obstacle_barrier_m": 0.3}),
        ("geodesic", {"obstacle_aggregate": "sum", "obstacle_barrier_m": 0.3}),
        (
            "geodesic",
            {"obstacle_aggregate": "nearest", "zone_switch": "predicted", "zone_ramp_m": 0.1},
        ),
        ("geodesic", {"obstacle_aggregate": "sum", "zone_switch": "predicted", "zone_ramp_m": 0.1}),
        ("straight", {"zone_switch": "predicted", "zone_ramp_m": 0.1}),
    ],
)
def test_the_analytic_gradient_is_the_objectives_derivative(
    layout: ObservationLayout, random_observations, make_observation, distance_path, options
):
    config = NMPFCConfig(distance_path=distance_path, **options)
    controller = NMPFC(config, PLANT, layout)
    observations = random_observations(16, 3)
    obstacle_aggregate = options.get("obstacle_aggregate")
    target_clearance_m = options.get("target_clearance_m")
    if obstacle_aggregate is not None:
        assert controller.objective.params.obstacle_aggregate == obstacle_aggregate
        observations = _corridor_observations(make_observation, 16, 3)
    if target_clearance_m is not None:
        assert controller.objective.params.target_clearance_m == target_clearance_m
        observations = _near_target_observations(make_observation, 16, 3)
    scene, weights, controls = _scene_and_controls(controller, observations, 4)
    rollout = controller.predictor.rollout
    values, gradients = controller.objective.gradient(scene, weights, rollout, controls)
    poses = controller.predictor.robot_poses(scene, controls)
    expected = controller.objective.evaluate(scene, weights, poses, controls)
    # The fused pass keeps the value's float order: the same bits as evaluate.
    np.testing.assert_array_equal(values, expected)
    if "obstacle_barrier_m" in options:
        # Some candidates pass within the barrier of a capsule, where it counts.
        plain = NMPFC(dataclasses.replace(config, obstacle_barrier_m=0.0), PLANT, layout)
        assert np.any(plain.objective.evaluate(scene, weights, poses, controls) < expected)
    elif "zone_switch" in options:
        # Some candidates pass into a zone, where the predicted switch weighs them otherwise.
        now = NMPFC(dataclasses.replace(config, zone_switch="now"), PLANT, layout)
        _, now_weights, _ = _scene_and_controls(now, observations, 4)
        assert np.any(now.objective.evaluate(scene, now_weights, poses, controls) != expected)
    elif obstacle_aggregate is not None and target_clearance_m is None:
        # Some candidates pass within D_O of two capsules, where nearest and sum differ.
        summed = NMPFC(dataclasses.replace(config, obstacle_aggregate="sum"), PLANT, layout)
        assert np.any(summed.objective.evaluate(scene, weights, poses, controls) != expected)
    if target_clearance_m is not None:
        # Some candidates come within D_T of the target, where its share counts.
        plain = NMPFC(dataclasses.replace(config, target_clearance_m=0.0), PLANT, layout)
        assert np.any(plain.objective.evaluate(scene, weights, poses, controls) < expected)
    flat = controls.reshape(*controls.shape[:2], -1)
    numeric = np.empty_like(gradients)
    for j in range(flat.shape[2]):
        up, down = flat.copy(), flat.copy()
        up[..., j] += H
        down[..., j] -= H
        plus, _ = controller.objective.gradient(scene, weights, rollout, up.reshape(controls.shape))
        minus, _ = controller.objective.gradient(
            scene, weights, rollout, down.reshape(controls.shape)
        )
        numeric[..., j] = (plus - minus) / (2 * H)
    error = np.abs(gradients - numeric) / (1.0 + np.abs(numeric))
    # A few candidates may straddle a kink (a field cell's edge, a clip) within the spacing.
    assert np.mean(error < 1e-4) >= 0.99, np.sort(error.ravel())[-5:]
    assert np.median(error) < 1e-6


def test_a_solve_on_the_analytic_gradient_is_as_good_as_on_differences(
    layout: ObservationLayout, random_observations
):
    observations = random_observations(40, 9)
    costs = {}
    for gradient in ("differences", "analytic"):
        controller = NMPFC(dataclasses.replace(NMPFCConfig(), gradient=gradient), PLANT, layout)
        scene = controller.predictor.decode(observations)
        _, value, _ = controller._minimise(scene, None)
        costs[gradient] = value
    assert np.all(np.isfinite(costs["analytic"]))
    assert np.mean(costs["analytic"] / costs["differences"]) <= 1.005


def test_an_unknown_gradient_is_refused_by_name():
    with pytest.raises(ValueError, match="NMPFCConfig.gradient"):
        NMPFCConfig(gradient="adjoint")  # type: ignore[arg-type]


def test_an_unknown_obstacle_aggregate_is_refused_by_name():
    with pytest.raises(ValueError, match="NMPFCConfig.obstacle_aggregate"):
        NMPFCConfig(obstacle_aggregate="max")  # type: ignore[arg-type]


@pytest.mark.parametrize("value", [-0.1, float("inf"), True, "0.4"])
def test_a_bad_target_clearance_is_refused_by_name(value):
    with pytest.raises(ValueError, match="NMPFCConfig.target_clearance_m"):
        NMPFCConfig(target_clearance_m=value)  # type: ignore[arg-type]


def test_the_expert_takes_the_rewards_target_clearance_only_when_set_to_none():
    assert NMPFCConfig(target_clearance_m=None).expert_cost.target_clearance_m == 0.0
    assert NMPFCConfig().expert_cost.target_clearance_m == 0.4  # the expert's default
    assert NMPFCConfig(target_clearance_m=0.2).expert_cost.target_clearance_m == 0.2
    assert NMPFCConfig().expert_cost.target_clearance_gain == 1.0
    assert NMPFCConfig(target_clearance_gain=2.0).expert_cost.target_clearance_gain == 2.0


@pytest.mark.parametrize("value", [-1.0, float("nan"), True])
def test_a_bad_target_clearance_gain_is_refused_by_name(value):
    with pytest.raises(ValueError, match="NMPFCConfig.target_clearance_gain"):
        NMPFCConfig(target_clearance_gain=value)  # type: ignore[arg-type]
