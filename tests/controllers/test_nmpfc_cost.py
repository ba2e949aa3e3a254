"""The NMPFC objective, term by term, against values computed by hand.

With zero body velocity and zero controls the robot stays where it is, so every predicted step
sees the same geometry and each term's horizon sum is ``Np`` times a number worked out below.
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest

from controllers.nmpfc import NMPFC, NMPFCConfig
from controllers.planning import PlannerConfig
from envs.config import EnvConfig
from envs.cost import CostParams
from envs.layout import ObservationLayout
from envs.plant import Plant
from envs.scenarios import get_scenario
from tests import oracles

PLANT = Plant.of(EnvConfig(), get_scenario("paper_wall"))
"""The default world, stated: the controllers take no default of their own."""

PAPER_OB = {
    "obstacle_weight": None,
    "obstacle_aggregate": None,
    "target_clearance_m": None,
    "planner": PlannerConfig(),
}
"""The expert's Ob term as the reward's (the paper's lambda_4 500, summed over capsules, no
target term) and the planner's goal where the camera sees the target (no way clearance), which
the hand-computed values below assume."""

NP = 7
STOP = np.zeros((2, 3))


def _terms(controller: NMPFC, observation: np.ndarray, controls: np.ndarray = STOP) -> dict:
    """Horizon sums of the unweighted state terms for one candidate."""
    scene = controller.predictor.decode(observation[None])
    poses = controller.predictor.robot_poses(scene, controls[None, None])
    return {
        key: float(value.sum())
        for key, value in controller.objective.stage_terms(scene, poses).items()
    }


@pytest.fixture
def controller(layout: ObservationLayout) -> NMPFC:
    return NMPFC(NMPFCConfig(**PAPER_OB), PLANT, layout)


def test_distance_term_is_the_absolute_gap_to_d_val(controller, make_observation):
    far = _terms(controller, make_observation(target=(2.5, 0.0)))
    near = _terms(controller, make_observation(target=(0.4, 0.0)))
    assert far["D"] == pytest.approx(NP * 1.5)
    assert near["D"] == pytest.approx(NP * 0.6)


def test_orientation_term_is_the_wrapped_heading_error(controller, make_observation):
    terms = _terms(controller, make_observation(heading=math.pi / 2, target=(2.0, 0.0)))
    assert terms["Or"] == pytest.approx(NP * math.pi / 2)
    behind = _terms(controller, make_observation(heading=0.9 * math.pi, target=(-2.0, -0.1)))
    bearing = math.atan2(-0.1, -2.0)
    assert behind["Or"] == pytest.approx(NP * abs(0.9 * math.pi - bearing - 2 * math.pi))


def test_covariance_term_alone_is_the_determinant_ratio(controller, make_observation):
    # One robot at 2 m: sr = 0.02 + 0.04 * 2, st = 0.01 + 0.02 * 2; normalised at D_val = 1 m.
    terms = _terms(controller, make_observation(target=(2.0, 0.0)))
    ratio = ((0.10 * 0.05) / (0.06 * 0.03)) ** 2
    assert terms["C"] == pytest.approx(NP * ratio)


def test_covariance_term_with_a_perpendicular_mate(controller, make_observation):
    # Robot at 1 m along x, mate at 1 m along y: the information matrices add to
    # diag(1/sr^2 + 1/st^2, 1/st^2 + 1/sr^2), so det(Sigma_merged) = 1 / (1/sr^2 + 1/st^2)^2.
    terms = _terms(controller, make_observation(target=(1.0, 0.0), mates=[(1.0, -1.0)]))
    sr, st = 0.06, 0.03
    merged_det = 1.0 / (1 / sr**2 + 1 / st**2) ** 2
    assert terms["C"] == pytest.approx(NP * merged_det / (sr * st) ** 2)


def test_information_balance_is_one_minus_the_covariance_efficiency(controller, make_observation):
    # Alone, a robot's information is unbalanced by (q - p) / (p + q) = 3/5 (st = sr / 2).
    alone = _terms(controller, make_observation(target=(2.0, 0.0)))
    assert alone["I"] == pytest.approx(NP * 0.36)
    # A perpendicular mate balances it; one on the same line of sight does not help.
    perpendicular = _terms(controller, make_observation(target=(1.0, 0.0), mates=[(1.0, -1.0)]))
    assert perpendicular["I"] == pytest.approx(0.0, abs=1e-12)
    opposite = _terms(controller, make_observation(target=(1.0, 0.0), mates=[(2.0, 0.0)]))
    assert opposite["I"] == pytest.approx(NP * 0.36)
    # Three robots 60 degrees apart on the ring, from the first one's view.
    angles = np.radians([180.0, 240.0, 300.0])
    target = np.array([1.0, 0.0])
    mates = [tuple(target + (np.cos(a), np.sin(a))) for a in angles[1:]]
    balanced = _terms(controller, make_observation(target=tuple(target), mates=mates))
    assert balanced["I"] == pytest.approx(0.0, abs=1e-12)


def test_position_term_follows_the_target_velocity(controller, make_observation):
    still = _terms(controller, make_observation(target=(2.0, 0.0)))
    assert still["P"] == 0.0
    p_val = controller.config.expert_cost.position_coefficient
    # Target ahead moving away along +x at 0.5 m/s: p_hat . v_hat = 1 at every step.
    away = _terms(controller, make_observation(target=(2.0, 0.0), target_velocity=(0.5, 0.0)))
    assert away["P"] == pytest.approx(NP * abs(p_val + 1.0))
    # Moving across the line of sight: the cosine changes as the target moves, step by step.
    across = _terms(controller, make_observation(target=(2.0, 0.0), target_velocity=(0.0, 1.0)))
    times = 0.04 * np.arange(1, NP + 1)
    cosines = times / np.hypot(2.0, times)
    assert across["P"] == pytest.approx(float(np.sum(np.abs(p_val + cosines))))


def test_mate_term_is_linear_in_surface_clearance(controller, make_observation):
    # Mate centre 0.8 m away: clearance 0.8 - 2 * 0.25 = 0.3 m, penalty 1 - 0.3 / 0.5 = 0.4.
    terms = _terms(controller, make_observation(mates=[(0.8, 0.0)]))
    assert terms["M"] == pytest.approx(NP * 0.4)


def test_mates_move_at_their_velocity_from_the_entry_age(controller, make_observation):
    # A mate reported 0.1 s ago at 1.0 m, closing at 1 m/s: at step i it is 0.9 - 0.04 i away.
    terms = _terms(
        controller,
        make_observation(mates=[(1.0, 0.0)], mate_velocities=[(-1.0, 0.0)], mate_ages=[0.1]),
    )
    distance = 0.9 - 0.04 * np.arange(1, NP + 1)
    assert terms["M"] == pytest.approx(float(np.sum(1.0 - (distance - 0.5) / 0.5)))


def test_obstacle_term_is_linear_in_clearance_from_the_robot_surface(controller, make_observation):
    # Wall centre line 0.6 m behind, half thickness 0.05: clearance 0.6 - 0.05 - 0.25 = 0.3 m.
    terms = _terms(controller, make_observation(capsules=[(-0.6, -1.0, -0.6, 1.0, 0.05)]))
    assert terms["Ob"] == pytest.approx(NP * 0.4)


def test_effort_term_is_the_one_norm_of_control_changes(layout, make_observation):
    # Only the effort weighs: the cost is lambda_5 times the one-norm of the control changes,
    # the first one from the command the observation reports as last applied.
    zero = {f"weight_{name}": 0.0 for name in ("covariance", "distance", "orientation")}
    zero |= {f"weight_{name}": 0.0 for name in ("position", "mates", "obstacles")}
    controller = NMPFC(
        NMPFCConfig(**PAPER_OB, cost=CostParams(**zero), information_balance=0.0), PLANT, layout
    )
    observation = make_observation(last_action=(0.2, 0.0, -0.5))
    previous = np.array([0.3, 0.0, -1.5])
    controls = np.array([[0.5, 0.1, 0.0], [0.5, -0.1, 0.0]])
    expected = np.abs(controls[0] - previous).sum() + np.abs(controls[1] - controls[0]).sum()
    assert controller.cost(observation, controls) == pytest.approx(5.0 * expected)


def test_total_cost_is_the_weighted_sum(controller, make_observation):
    observation = make_observation(
        heading=math.pi / 2,
        target=(2.0, 0.0),
        mates=[(0.8, 0.0)],
        capsules=[(-0.6, -1.0, -0.6, 1.0, 0.05)],
        last_action=(0.2, 0.0, 0.0),
    )
    # Heading off by pi/2 everywhere, distance gap 1, mate and wall penalties 0.4 each.
    c = ((0.10 * 0.05) / (0.06 * 0.03)) ** 2
    terms = _terms(controller, observation)
    info, imbalance = terms["C"] / NP, terms["I"] / NP
    assert info < c  # the mate's information lowers it; the exact value is tested above
    kappa = controller.config.information_balance
    stage = 505 * (info + kappa * imbalance) + 918 * 1.0 + 297 * math.pi / 2 + 500 * 0.4 + 500 * 0.4
    expected = NP * stage + 5 * 0.3
    assert controller.cost(observation, STOP) == pytest.approx(expected)


@pytest.mark.parametrize("zone_switch", ["now", "predicted"])
def test_protection_zone_cuts_attraction_and_boosts_the_obstacle(
    layout, make_observation, zone_switch
):
    # A robot at rest stays where it is: the zone switched now holds at every predicted step.
    controller = NMPFC(NMPFCConfig(**PAPER_OB, zone_switch=zone_switch), PLANT, layout)
    # Clearance 0.4 - 0.05 - 0.25 = 0.1 m, inside the 0.2 m obstacle protection zone.
    observation = make_observation(target=(2.0, 0.0), capsules=[(-0.4, -1.0, -0.4, 1.0, 0.05)])
    terms = _terms(controller, observation)
    # The information balance is part of C: the zone cuts it with C.
    covariance = (terms["C"] + controller.config.information_balance * terms["I"]) / NP
    expected = NP * (0.1 * (505 * covariance + 918 * 1.0) + 5000 * (1 - 0.1 / 0.5))
    assert controller.cost(observation, STOP) == pytest.approx(expected)
    without = NMPFC(NMPFCConfig(**PAPER_OB, cost=CostParams(protection_zones=False)), PLANT, layout)
    nominal = NP * (505 * covariance + 918 * 1.0 + 500 * (1 - 0.1 / 0.5))
    assert without.cost(observation, STOP) == pytest.approx(nominal)


@pytest.mark.parametrize("ramp_m", [0.0, 0.1])
def test_the_predicted_switch_weighs_each_predicted_state_by_its_own_zone(
    layout, make_observation, ramp_m
):
    # Driving at a wall from 0.25 m of clearance, the robot enters the 0.2 m zone within the
    # horizon: each step's weights are the reward's switch at that step's clearance.
    config = NMPFCConfig(**PAPER_OB, zone_switch="predicted", zone_ramp_m=ramp_m)
    controller = NMPFC(config, PLANT, layout)
    wall = np.array([[-0.55, -1.0, -0.55, 1.0, 0.05]])
    observation = make_observation(
        target=(2.0, 0.0), capsules=wall.tolist(), velocity=(-0.4, 0.0, 0.0)
    )
    controls = np.array([[-0.6, 0.0, 0.0], [-0.6, 0.0, 0.0]])
    scene = controller.predictor.decode(observation[None])
    poses = controller.predictor.robot_poses(scene, controls[None, None])[0, 0]
    terms = controller.objective.stage_terms(scene, poses[None, None])
    params = controller.objective.params
    # The wall as the robot observes it (float32).
    observed = scene.capsules[0][scene.capsule_mask[0]]
    clearance = np.array([oracles.capsule_clearance(p[:2], observed, 0.25)[0] for p in poses])
    assert clearance[0] > params.obstacle_protection_m > clearance[-1]
    # CE: the first control against the last command (zero); the second repeats the first.
    expected = params.weight_effort * np.abs(controls[0]).sum()
    kappa = config.information_balance
    for i, gap in enumerate(clearance):
        depth = oracles.zone_depth(np.array([gap]), params.obstacle_protection_m, ramp_m)
        w = oracles.zone_weights(params, 0.0, depth)
        expected += w[0] * (terms["C"][0, 0, i] + kappa * terms["I"][0, 0, i])
        expected += sum(
            w[k] * terms[key][0, 0, i] for k, key in enumerate("D Or P M Ob".split(), 1)
        )
    assert controller.cost(observation, controls) == pytest.approx(expected, rel=1e-12)
    now = NMPFC(dataclasses.replace(config, zone_switch="now"), PLANT, layout)
    assert now.cost(observation, controls) != pytest.approx(expected, rel=1e-3)


def test_an_unknown_zone_switch_is_refused_by_name():
    with pytest.raises(ValueError, match="NMPFCConfig.zone_switch"):
        NMPFCConfig(zone_switch="later")  # type: ignore[arg-type]


def test_prediction_start_drops_the_first_steps(layout, make_observation):
    controller = NMPFC(NMPFCConfig(**PAPER_OB, prediction_start=3), PLANT, layout)
    terms = _terms(controller, make_observation(target=(2.5, 0.0)))
    assert terms["D"] == pytest.approx((NP - 2) * 1.5)


def test_far_obstacles_are_pruned_without_changing_the_cost(layout, make_observation):
    controller = NMPFC(NMPFCConfig(**PAPER_OB), PLANT, layout)
    walls = [(-0.6, -1.0, -0.6, 1.0, 0.05), (3.5, -1.0, 3.5, 1.0, 0.05)]
    with_far = make_observation(target=(2.0, 0.5), capsules=walls, velocity=(0.5, 0.2, 0.3))
    rng = np.random.default_rng(0)
    candidates = rng.uniform(
        controller.plant.model.lower, controller.plant.model.upper, size=(16, 2, 3)
    )
    scene = controller.predictor.decode(with_far[None])
    clearance = controller.predictor.obstacle_clearance_now(scene)
    weights = controller.objective.weights(scene, clearance)
    poses = controller.predictor.robot_poses(scene, candidates[None])
    unpruned = controller.objective.evaluate(scene, weights, poses, candidates[None])[0]
    np.testing.assert_allclose(controller.costs(with_far, candidates), unpruned, rtol=1e-12)
    relevant = controller.objective.relevant_obstacles(
        clearance, controller.predictor.reach_m(scene)
    )
    assert relevant[0].tolist() == [True, False]


def test_cost_takes_batches_of_candidates(controller, make_observation):
    observation = make_observation(mates=[(1.0, 1.0)], capsules=[(0.0, -1.0, 1.0, -1.0, 0.1)])
    candidates = np.random.default_rng(1).uniform(-1.0, 1.0, size=(3, 5, 2, 3))
    batch = controller.costs(observation, candidates)
    assert batch.shape == (3, 5)
    assert batch[2, 4] == controller.cost(observation, candidates[2, 4])
