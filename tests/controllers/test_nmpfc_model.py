"""The NMPFC predictor against envs.kinematics, and the decoding of observations."""

from __future__ import annotations

import math

import numpy as np
import pytest

from controllers.nmpfc import NMPFC, NMPFCConfig
from controllers.nmpfc.config import EXPERT_PLANNER
from controllers.planning import PlannerConfig
from envs.config import EnvConfig
from envs.cost import TERM_KEYS
from envs.kinematics import OmniModel, RolloutPlan
from envs.layout import ObservationLayout
from envs.plant import Plant
from envs.scenarios import get_scenario
from tests import oracles

PLANT = Plant.of(EnvConfig(), get_scenario("paper_wall"))
"""The default world, stated: the controllers take no default of their own."""


@pytest.fixture
def controller(layout: ObservationLayout) -> NMPFC:
    return NMPFC(NMPFCConfig(), PLANT, layout)


def test_predicted_poses_match_the_world_frame_rollout(controller, make_observation):
    position, heading = np.array([1.3, -0.7]), 2.4
    body = np.array([0.4, -0.2, 0.8])
    c, s = math.cos(heading), math.sin(heading)
    world_velocity = (c * body[0] - s * body[1], s * body[0] + c * body[1], body[2])
    observation = make_observation(position=position, heading=heading, velocity=world_velocity)
    controls = np.random.default_rng(3).uniform(-1.5, 1.5, size=(5, 2, 3))

    scene = controller.predictor.decode(observation[None])
    predicted = controller.predictor.robot_poses(scene, controls[None])[0]

    pose = np.broadcast_to([*position, heading], (5, 3))
    model = OmniModel()
    plan = RolloutPlan.build(model, 7, 2, 0.04, 4)
    expected, _ = oracles.rollout(plan, model, pose, body, controls)
    # The observation is float32; the predictor works relative to the robot's own position.
    np.testing.assert_allclose(predicted[..., :2] + position, expected[..., :2], atol=1e-5)
    np.testing.assert_allclose(predicted[..., 2], expected[..., 2], atol=1e-5)


def test_target_moves_at_its_cte_velocity(controller, make_observation):
    observation = make_observation(
        position=(1.0, 1.0), target=(2.0, 0.5), target_velocity=(0.5, -0.25)
    )
    scene = controller.predictor.decode(observation[None])
    times = 0.04 * np.arange(1, 8)
    expected = np.array([1.0, -0.5]) + times[:, None] * np.array([0.5, -0.25])
    np.testing.assert_allclose(scene.target_xy[0], expected, atol=1e-6)


def test_mates_are_compacted_and_extrapolated(controller, layout, make_observation):
    observation = make_observation(
        mates=[(1.0, 0.0)], mate_velocities=[(0.0, 1.0)], mate_ages=[0.2]
    )
    # Move the real mate to the last slot: decoding must still find it first.
    fields = layout.unpack(observation.copy())
    moved = observation.copy()
    for name in ("mate_mask", "mate_position", "mate_velocity", "mate_age"):
        value = fields[name].copy()
        layout.pack({name: value[::-1]}, moved)
    scene = controller.predictor.decode(np.stack([observation, moved]))
    assert scene.mate_mask.shape == (2, 1) and scene.mate_mask.all()
    np.testing.assert_allclose(scene.mates_now, [[[1.0, 0.2]], [[1.0, 0.2]]], atol=1e-6)
    np.testing.assert_allclose(scene.mates_xy[0, -1, 0], [1.0, 0.2 + 0.28], atol=1e-6)


def test_mates_slower_than_the_gate_are_predicted_still(layout, make_observation):
    # One gate whatever the target does (the still-target gate is the next test's).
    config = NMPFCConfig(mate_speed_gate_mps=0.3, still_mate_speed_gate_mps=None)
    gated = NMPFC(config, PLANT, layout)
    observation = make_observation(
        mates=[(1.0, 0.0), (-1.0, 0.0)],
        mate_velocities=[(0.0, 0.2), (0.0, 0.5)],
        mate_ages=[0.2, 0.2],
    )
    scene = gated.predictor.decode(observation[None])
    # The slow mate holds its RTDB position over the entry's age and the horizon; the fast one
    # is extrapolated as without a gate.
    np.testing.assert_allclose(scene.mates_now[0], [[1.0, 0.0], [-1.0, 0.1]], atol=1e-6)
    np.testing.assert_allclose(scene.mates_xy[0, -1], [[1.0, 0.0], [-1.0, 0.1 + 0.14]], atol=1e-6)


def test_a_still_target_gates_mates_with_its_own_threshold(layout, make_observation):
    gated = NMPFC(
        NMPFCConfig(mate_speed_gate_mps=0.3, still_mate_speed_gate_mps=0.6), PLANT, layout
    )
    mates = {"mates": [(1.0, 0.0)], "mate_velocities": [(0.0, 0.5)], "mate_ages": [0.2]}
    still = make_observation(target=(0.0, 1.0), target_velocity=(0.0, 0.0), **mates)
    moving = make_observation(target=(0.0, 1.0), target_velocity=(0.8, 0.0), **mates)
    scene = gated.predictor.decode(np.stack([still, moving]))
    # Around the still target the 0.5 m/s mate is below 0.6 and holds still; beside the moving
    # one it is above 0.3 and extrapolated.
    np.testing.assert_allclose(scene.mates_xy[0, -1], [[1.0, 0.0]], atol=1e-6)
    np.testing.assert_allclose(scene.mates_xy[1, -1], [[1.0, 0.1 + 0.14]], atol=1e-6)


@pytest.mark.parametrize(
    "field, value", [("still_mate_speed_gate_mps", -0.1), ("zone_ramp_m", float("nan"))]
)
def test_bad_gate_and_ramp_settings_are_refused_by_name(field, value):
    with pytest.raises(ValueError, match=field):
        NMPFCConfig(**{field: value})


def test_body_velocity_and_previous_command_are_decoded(controller, make_observation):
    observation = make_observation(
        heading=math.pi / 2, velocity=(0.0, 0.7, 0.3), last_action=(1.0, -1.0, 0.5)
    )
    scene = controller.predictor.decode(observation[None])
    np.testing.assert_allclose(scene.body_velocity[0], [0.7, 0.0, 0.3], atol=1e-6)
    np.testing.assert_allclose(scene.previous_command[0], [1.5, -1.5, 1.5], atol=1e-6)


def test_non_finite_rows_decode_as_zeros(controller, make_observation):
    bad = make_observation()
    bad[3] = np.nan
    scene = controller.predictor.decode(np.stack([make_observation(), bad]))
    assert scene.finite.tolist() == [True, False]
    assert np.all(np.isfinite(scene.target_xy)) and not scene.target_known[1]


WALL = (1.1, -0.55, 1.1, 0.85, 0.05)


def test_detour_rounds_the_nearer_end_of_a_blocking_wall(layout, make_observation):
    # The paper's wall between robot 1 and the ball: the lower end is the shorter way.
    observation = make_observation(
        position=(2.2, -0.2), heading=math.pi, target=(0.0, -0.2), capsules=[WALL]
    )
    controller = NMPFC(NMPFCConfig(distance_path="detour"), PLANT, layout)
    scene = controller.predictor.decode(observation[None])
    assert scene.blocked[0]
    # 0.05 wall radius + 0.25 robot radius + 0.3 margin past the end at y = -0.55.
    np.testing.assert_allclose(scene.detour_xy[0] + (2.2, -0.2), [1.1, -1.15], atol=1e-6)


def test_no_detour_when_the_way_is_clear_or_the_robot_is_on_the_ring(layout, make_observation):
    clear = make_observation(position=(2.2, -2.0), target=(0.0, -0.2), capsules=[WALL])
    # The ring at D_val = 1 m is reached before the wall would be: nothing to round.
    inside = make_observation(position=(0.5, -0.2), target=(0.0, -0.2), capsules=[WALL])
    controller = NMPFC(NMPFCConfig(distance_path="detour"), PLANT, layout)
    scene = controller.predictor.decode(np.stack([clear, inside]))
    assert not scene.blocked.any()


def _d_term(layout, config: NMPFCConfig, observation: np.ndarray, controls: np.ndarray):
    """The unweighted D term ``(1, C, Np)`` of ``controls`` ``(1, C, Nc, 3)`` from one
    observation, for an NMPFC with ``config``."""
    controller = NMPFC(config, PLANT, layout)
    scene = controller.predictor.decode(observation[None])
    poses = controller.predictor.robot_poses(scene, controls)
    return controller.objective.stage_terms(scene, poses)["D"]


def test_detour_lengthens_the_distance_term(layout, make_observation):
    observation = make_observation(
        position=(2.2, -0.2), heading=math.pi, target=(0.0, -0.2), capsules=[WALL]
    )
    stop = np.zeros((1, 1, 2, 3))
    configs = {
        "straight": NMPFCConfig(distance_path="straight"),
        "routed": NMPFCConfig(distance_path="detour"),
        "geodesic": NMPFCConfig(),
    }
    terms = {name: _d_term(layout, c, observation, stop)[0, 0, 0] for name, c in configs.items()}
    detour = np.array([1.1, -1.15])
    path = np.hypot(*(detour - (2.2, -0.2))) + np.hypot(*(detour - (0.0, -0.2)))
    assert terms["straight"] == pytest.approx(2.2 - 1.0, abs=1e-6)
    assert terms["routed"] == pytest.approx(path - 1.0, abs=1e-6)
    # The geodesic term ends where the ball comes into sight below the wall, then runs along
    # the line of sight: longer than the straight term, shorter than the detour's two legs.
    assert terms["straight"] < terms["geodesic"] < terms["routed"]


def test_the_geodesic_term_is_the_papers_where_nothing_hides_the_target(layout, make_observation):
    observation = make_observation(
        position=(2.2, -2.0), heading=math.pi, target=(0.0, -0.2), capsules=[WALL]
    )
    controls = np.random.default_rng(0).uniform(-1.0, 1.0, (1, 16, 2, 3))
    terms = {}
    for path in ("straight", "geodesic"):
        # The camera's line of sight as the goal (PlannerConfig's default); the expert's way
        # clearance departs from the paper's term beside a wall's end (below).
        config = NMPFCConfig(distance_path=path, planner=PlannerConfig())
        terms[path] = _d_term(layout, config, observation, controls)
    np.testing.assert_array_equal(terms["geodesic"], terms["straight"])


def test_the_way_clearance_leads_past_a_wall_end_the_disc_would_graze(layout, make_observation):
    """The expert's default planner (way clearance 0.2 m): where the robot's straight way to the
    ring passes the wall's end closer than that, the D term is longer than the paper's."""
    observation = make_observation(
        position=(2.2, -2.0), heading=math.pi, target=(0.0, -0.2), capsules=[WALL]
    )
    stop = np.zeros((1, 1, 2, 3))
    terms = {}
    for name, planner in (("sight", PlannerConfig()), ("way", EXPERT_PLANNER)):
        terms[name] = _d_term(layout, NMPFCConfig(planner=planner), observation, stop)[0, 0, 0]
    assert EXPERT_PLANNER.way_clearance_m == 0.2
    assert terms["sight"] < terms["way"] < terms["sight"] + 0.5


def _behind_and_in_sight(make_observation) -> np.ndarray:
    """Robot 0 with the paper's wall between it and the ball; robot 1 in sight of the ball."""
    return np.stack(
        [
            make_observation(
                position=(2.2, -0.2), heading=math.pi, target=(0.0, -0.2), capsules=[WALL]
            ),
            make_observation(
                position=(2.2, -2.0), heading=math.pi, target=(0.0, -0.2), capsules=[WALL]
            ),
        ]
    )


def test_the_path_excess_is_the_way_round_the_wall_and_zero_in_sight(layout, make_observation):
    batch = _behind_and_in_sight(make_observation)
    # The camera's sight decides "in sight"; the excess is measured for the gate that reads it.
    config = NMPFCConfig(planner=PlannerConfig(), information_gate_m=0.2)
    scene = NMPFC(config, PLANT, layout).predictor.decode(batch)
    # Round the wall's lower end and back: well over the straight 1.2 m to the ring.
    assert scene.path_excess_m[0] > 0.3
    assert scene.path_excess_m[1] == 0.0
    straight = NMPFC(NMPFCConfig(distance_path="straight", information_gate_m=0.2), PLANT, layout)
    np.testing.assert_array_equal(straight.predictor.decode(batch).path_excess_m, [0.0, 0.0])
    ungated = NMPFC(NMPFCConfig(planner=PlannerConfig()), PLANT, layout).predictor.decode(batch)
    np.testing.assert_array_equal(ungated.path_excess_m, [0.0, 0.0])


def test_the_information_gate_turns_c_off_only_where_the_way_is_long(layout, make_observation):
    batch = _behind_and_in_sight(make_observation)
    gated = NMPFC(NMPFCConfig(information_gate_m=0.2, planner=PlannerConfig()), PLANT, layout)
    plain = NMPFC(NMPFCConfig(planner=PlannerConfig()), PLANT, layout)
    _, weights = gated._weighted_scene(gated.predictor.decode(batch), None)
    _, reference = plain._weighted_scene(plain.predictor.decode(batch), None)
    column = TERM_KEYS.index("C")
    assert weights[0, column] == 0.0 and reference[0, column] > 0.0
    np.testing.assert_array_equal(weights[1], reference[1])
    np.testing.assert_array_equal(np.delete(weights[0], column), np.delete(reference[0], column))
