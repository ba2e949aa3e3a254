"""Mates in the planner's map: a parked mate closes a door, a moving one does not."""

from __future__ import annotations

import math

import numpy as np
import pytest

from controllers import PotentialField, PotentialFieldConfig
from controllers.nmpfc import NMPFC, NMPFCConfig
from controllers.planning import PlannerConfig
from envs.config import EnvConfig
from envs.plant import Plant
from envs.scenarios import get_scenario
from tests.controllers.conftest import ROBOT_RADIUS_M, planner_fields

PLANT = Plant.of(EnvConfig(), get_scenario("paper_wall"))

# The robot at the origin in a corridor along x, closed at its left end; the target beyond
# that end, hidden from everywhere inside. The ways out: a door 1.2 m wide (1.1 m clear) in
# the top wall near the robot, which a parked mate closes, and the open right end, 3 m away.
CORRIDOR = np.array(
    [
        [-0.8, -0.8, -0.8, 0.8, 0.05],
        [-0.8, 0.8, 0.05, 0.8, 0.05],
        [1.25, 0.8, 3.0, 0.8, 0.05],
        [-0.8, -0.8, 3.0, -0.8, 0.05],
    ]
)
RIGHT_END = np.array([[3.0, -0.8, 3.0, 0.8, 0.05]])
TARGET = np.array([-3.0, 0.0])
IN_THE_DOOR = (0.65, 0.8)


def _fields(
    mates: list[tuple[float, float]],
    speed_mps: float = 0.0,
    walls: np.ndarray = CORRIDOR,
    **config: float,
):
    mates_xy = np.array(mates, dtype=np.float64).reshape(1, -1, 2)
    velocity = np.zeros_like(mates_xy)
    velocity[..., 0] = speed_mps
    return planner_fields(
        PlannerConfig(max_extent_m=10.0, **config),
        TARGET[None],
        walls[None],
        force=True,
        mates_xy=mates_xy,
        mates_velocity=velocity,
    )


def _value(fields) -> float:
    return float(fields.value(np.zeros((1, 1, 2)))[0, 0])


def test_a_parked_mate_in_the_door_sends_the_path_round_the_other_way() -> None:
    walls_only = _fields([])
    parked = _fields([IN_THE_DOOR])
    assert walls_only.status_names() == parked.status_names() == ("ok",)
    assert walls_only.path(np.zeros(2))[:, 1].max() > 0.8  # out through the door
    path = parked.path(np.zeros(2))
    assert path[:, 0].max() > 3.0  # out at the right end
    assert _value(parked) > _value(walls_only) + 4.0
    # The path keeps clear of the mate.
    assert np.hypot(*(path - IN_THE_DOOR).T).min() >= 2 * ROBOT_RADIUS_M


def test_a_moving_mate_and_a_map_without_mates_leave_the_walls_field() -> None:
    walls_only = _fields([])
    for fields in (
        _fields([IN_THE_DOOR], speed_mps=0.5),
        _fields([IN_THE_DOOR], mate_speed_mps=0.0),
    ):
        np.testing.assert_array_equal(fields.values, walls_only.values)
        assert fields.status_names() == walls_only.status_names()


def test_a_mate_closing_the_only_way_falls_back_to_the_walls_field() -> None:
    closed = np.concatenate([CORRIDOR, RIGHT_END])
    fields = _fields([IN_THE_DOOR], walls=closed)
    walls_only = _fields([], walls=closed)
    assert walls_only.status_names() == fields.status_names() == ("ok",)
    points = np.random.default_rng(0).uniform(-3.0, 3.0, (1, 200, 2))
    np.testing.assert_array_equal(fields.value(points), walls_only.value(points))


def test_a_mate_alone_builds_no_field() -> None:
    """Walls decide whether a field is needed: a mate on the line of sight in the open is the
    cost's mate term's to handle, and the distance stays the paper's."""
    fields = planner_fields(
        PlannerConfig(),
        np.array([[2.0, 0.0]]),
        np.zeros((1, 0, 5)),
        reach_m=np.array([0.6]),
        mates_xy=np.array([[[1.0, 0.0]]]),
        mates_velocity=np.zeros((1, 1, 2)),
    )
    assert fields.status_names() == ("straight",)


def test_the_predictor_puts_the_observed_mates_into_its_map(layout, make_observation) -> None:
    """A parked mate in the door between the robot and the ball makes the D term longer; with
    ``mate_speed_mps=0`` it is the walls' term."""
    walls = [tuple(wall) for wall in CORRIDOR]
    observation = make_observation(
        position=(0.0, 0.0),
        heading=math.pi,
        target=tuple(TARGET),
        capsules=walls,
        mates=[IN_THE_DOOR],
        mate_velocities=[(0.0, 0.0)],
    )
    layout_walls = make_observation(
        position=(0.0, 0.0), heading=math.pi, target=tuple(TARGET), capsules=walls
    )
    controls = np.zeros((1, 1, 2, 3))
    terms = {}
    for name, obs, speed in (
        ("mate", observation, 0.3),
        ("mate left out", observation, 0.0),
        ("no mate", layout_walls, 0.3),
    ):
        config = NMPFCConfig(planner=PlannerConfig(mate_speed_mps=speed))
        controller = NMPFC(config, PLANT, layout)
        scene = controller.predictor.decode(obs[None])
        poses = controller.predictor.robot_poses(scene, controls)
        terms[name] = float(controller.objective.stage_terms(scene, poses)["D"][0, 0, 0])
    assert terms["mate left out"] == pytest.approx(terms["no mate"], abs=1e-9)
    assert terms["mate"] > terms["no mate"] + 4.0


def test_the_apf_heads_for_the_far_end_when_a_mate_is_parked_in_the_door(
    layout, make_observation
) -> None:
    walls = [tuple(wall) for wall in CORRIDOR]
    commands = {}
    for name, mates in (("mate", [IN_THE_DOOR]), ("no mate", [])):
        observation = make_observation(
            position=(0.0, 0.0),
            heading=0.0,
            target=tuple(TARGET),
            capsules=walls,
            mates=mates,
            mate_velocities=[(0.0, 0.0)] * len(mates),
        )
        apf = PotentialField(PotentialFieldConfig(), PLANT, layout)
        commands[name] = apf.commands(observation[None].astype(np.float64))[0]
    # Heading 0: the command's first two entries are the world x and y velocities.
    assert commands["no mate"][1] > commands["no mate"][0] > 0.0  # mostly up, to the door
    assert commands["mate"][0] > abs(commands["mate"][1])  # mostly right, to the far end


def test_planner_config_names_a_bad_mate_speed() -> None:
    for bad in (-0.1, math.nan, "fast"):
        with pytest.raises(ValueError, match="PlannerConfig.mate_speed_mps"):
            PlannerConfig(mate_speed_mps=bad)  # type: ignore[arg-type]
    assert PlannerConfig(mate_speed_mps=math.inf).mate_speed_mps == math.inf
