"""The planner's map with the field's boundary walls (``PlannerConfig.field_boundary``) and the
expert's own Ob weight (``NMPFCConfig.obstacle_weight``)."""

from __future__ import annotations

import numpy as np
import pytest

from controllers import NMPFC, NMPFCConfig
from controllers.nmpfc.model import Scene
from controllers.planning import PlannerConfig
from envs import get_scenario
from envs.config import EnvConfig
from envs.cost import CostParams
from envs.layout import ObservationLayout
from envs.plant import Plant
from tests.controllers.conftest import build_observation

PLANT = Plant.of(EnvConfig(), get_scenario("maze"))
"""An 8 m x 6 m field: its top boundary wall lies along y = 3."""
ROBOT = (0.35, 1.0)
TARGET = (2.67, 1.5)
WALL = (1.33, -1.0, 1.33, 3.0, 0.05)
"""Between robot and target, from the top boundary down to y = -1: the way round is below."""


def field_value(scene: Scene, offset: tuple[float, float]) -> float:
    """The field's value at the node ``offset`` (m) from the robot."""
    h = PlannerConfig().resolution_m
    ix, iy = (int(round((offset[k] - scene.field_origin[0][k]) / h)) for k in (0, 1))
    return float(scene.field_values[0][iy, ix])


def decoded(layout: ObservationLayout, field_boundary: bool) -> Scene:
    controller = NMPFC(
        NMPFCConfig(planner=PlannerConfig(field_boundary=field_boundary)), PLANT, layout
    )
    observation = build_observation(layout, position=ROBOT, target=TARGET, capsules=[WALL])
    return controller.predictor.decode(observation[None].astype(np.float64))


def test_the_boundary_closes_the_way_round_a_wall_end_at_the_field_edge(
    layout: ObservationLayout,
) -> None:
    """The robot observes the wall but not the boundary it meets (as in the maze, where the 8
    nearest capsules leave it out): without the boundary in the map the field leads up, round
    the wall's top end, outside the field; with it, down round the open end."""
    without, with_boundary = decoded(layout, False), decoded(layout, True)
    up, down = (0.0, 0.5), (0.0, -0.5)
    assert field_value(without, up) < field_value(without, down)
    assert field_value(with_boundary, down) < field_value(with_boundary, up)
    # The way below: down 2 m to the wall's end, then up to the ring, longer than over the top.
    assert field_value(with_boundary, (0.0, 0.0)) > field_value(without, (0.0, 0.0)) + 1.0


def test_the_boundary_is_off_by_default_and_agrees_with_an_observed_boundary(
    layout: ObservationLayout,
) -> None:
    """Off by default; where the robot observes the top boundary itself, the field leads down
    with or without the boundary in the map, and the way is as long (within a cell)."""
    assert PlannerConfig().field_boundary is False
    top = (4.0, 3.0, -4.0, 3.0, 0.05)
    scenes = []
    for field_boundary in (False, True):
        controller = NMPFC(
            NMPFCConfig(planner=PlannerConfig(field_boundary=field_boundary)), PLANT, layout
        )
        observation = build_observation(layout, position=ROBOT, target=TARGET, capsules=[WALL, top])
        scenes.append(controller.predictor.decode(observation[None].astype(np.float64)))
    for scene in scenes:
        assert field_value(scene, (0.0, -0.5)) < field_value(scene, (0.0, 0.5))
    here = [field_value(scene, (0.0, 0.0)) for scene in scenes]
    assert abs(here[0] - here[1]) <= PlannerConfig().resolution_m


def test_the_experts_obstacle_weight_replaces_the_rewards() -> None:
    config = NMPFCConfig(cost=CostParams(), obstacle_weight=250.0)
    assert config.expert_cost.weight_obstacles == 250.0
    assert config.cost.weight_obstacles == CostParams().weight_obstacles
    assert NMPFCConfig(obstacle_weight=None).expert_cost.weight_obstacles == 500.0  # the reward's
    assert NMPFCConfig().expert_cost.weight_obstacles == 250.0  # the expert's default


@pytest.mark.parametrize("value", [-1.0, float("nan"), float("inf"), "250", True])
def test_a_bad_obstacle_weight_is_refused_by_name(value: object) -> None:
    with pytest.raises(ValueError, match="NMPFCConfig.obstacle_weight"):
        NMPFCConfig(obstacle_weight=value)  # type: ignore[arg-type]


@pytest.mark.parametrize("value", [1, "yes", None])
def test_a_bad_field_boundary_is_refused_by_name(value: object) -> None:
    with pytest.raises(ValueError, match="PlannerConfig.field_boundary"):
        PlannerConfig(field_boundary=value)  # type: ignore[arg-type]


def test_a_batch_of_robots_gets_the_boundary_relative_to_each(layout: ObservationLayout) -> None:
    controller = NMPFC(NMPFCConfig(planner=PlannerConfig(field_boundary=True)), PLANT, layout)
    here = build_observation(layout, position=ROBOT, target=TARGET, capsules=[WALL])
    other = build_observation(layout, position=(0.5, -0.5), target=TARGET, capsules=[WALL])
    batch = controller.predictor.decode(np.stack([other, here]).astype(np.float64))
    alone = decoded(layout, True)
    rows, cols = alone.field_values[0].shape
    np.testing.assert_array_equal(batch.field_values[1][:rows, :cols], alone.field_values[0])
