"""The potential-field baseline: attraction to the ring, eq. (2) repulsion, heading control."""

from __future__ import annotations

import math

import numpy as np
import pytest

from controllers import Controller, PotentialField, PotentialFieldConfig
from envs.config import EnvConfig
from envs.layout import ObservationLayout
from envs.plant import Plant
from envs.scenarios import get_scenario

PLANT = Plant.of(EnvConfig(), get_scenario("paper_wall"))
"""The default world, stated: the controllers take no default of their own."""


@pytest.fixture
def field(layout: ObservationLayout) -> PotentialField:
    return PotentialField(PotentialFieldConfig(), PLANT, layout)


def _command(field: PotentialField, observation: np.ndarray) -> np.ndarray:
    return field.commands(observation[None].astype(np.float64))[0]


def test_satisfies_the_controller_protocol(field):
    assert isinstance(field, Controller)


def test_moves_toward_a_distant_target_and_faces_it(field, make_observation):
    ahead = _command(field, make_observation(target=(3.0, 0.0)))
    assert ahead[0] == pytest.approx(1.0) and ahead[1] == pytest.approx(0.0, abs=1e-9)
    assert ahead[2] == pytest.approx(0.0, abs=1e-9)
    # Facing +y with the target at +x: it moves to its right (negative vn) and turns right.
    aside = _command(field, make_observation(heading=math.pi / 2, target=(3.0, 0.0)))
    assert aside[0] == pytest.approx(0.0, abs=1e-6) and aside[1] == pytest.approx(-1.0)
    assert aside[2] == pytest.approx(-3.0)


def test_backs_off_inside_the_ring_and_rests_on_it(field, make_observation):
    inside = _command(field, make_observation(target=(0.6, 0.0)))
    assert inside[0] == pytest.approx(-0.8)
    on_ring = _command(field, make_observation(target=(1.0, 0.0)))
    np.testing.assert_allclose(on_ring, 0.0, atol=1e-9)


def test_eq2_repulsion_pushes_away_from_a_wall(field, make_observation):
    # On the ring (no attraction), a wall 0.1 m from the robot's left surface pushes it to +x.
    wall = (-0.4, -1.0, -0.4, 1.0, 0.05)
    command = _command(
        field, make_observation(target=(0.0, 1.0), heading=math.pi / 2, capsules=[wall])
    )
    rho = 0.4 - 0.05 - 0.25
    speed = 0.05 * (1 / rho - 1 / 0.5) / rho**2
    # Facing +y, world +x is the robot's -vn direction.
    assert command[1] == pytest.approx(-min(speed, 1.0), rel=1e-4)
    assert command[0] == pytest.approx(0.0, abs=1e-6)
    far = _command(
        field,
        make_observation(
            target=(0.0, 1.0), heading=math.pi / 2, capsules=[(-2.0, -1.0, -2.0, 1.0, 0.05)]
        ),
    )
    np.testing.assert_allclose(far, 0.0, atol=1e-9)


def test_repels_from_a_close_mate(field, make_observation):
    command = _command(
        field, make_observation(target=(0.0, 1.0), heading=math.pi / 2, mates=[(0.7, 0.0)])
    )
    # Mate at +x, 0.2 m surface clearance: pushed to -x, which is +vn when facing +y.
    assert command[1] > 0.0 and abs(command[0]) < 1e-6


def test_stops_without_a_target_or_on_a_non_finite_observation(field, make_observation):
    actions, state = field.predict(
        np.stack([make_observation(target=None), np.full_like(make_observation(), np.nan)])
    )
    assert state is None
    np.testing.assert_array_equal(actions, np.zeros((2, 3), dtype=np.float32))


def test_predict_returns_normalised_float32_actions(field, make_observation):
    action, _ = field.predict(make_observation(heading=math.pi / 2, target=(3.0, 0.0)))
    assert action.dtype == np.float32 and action.shape == (3,)
    np.testing.assert_allclose(action, [0.0, -1.0 / 1.5, -1.0], atol=1e-6)


def test_config_rejects_bad_values_naming_the_field():
    with pytest.raises(ValueError, match="max_speed_mps"):
        PotentialFieldConfig(max_speed_mps=0.0)
    with pytest.raises(ValueError, match="heading_gain_per_s"):
        PotentialFieldConfig(heading_gain_per_s=True)
    with pytest.raises(ValueError, match="repulsion_gain"):
        PotentialFieldConfig(repulsion_gain=-1.0)


@pytest.mark.parametrize("distance_path", ["geodesic", "straight"])
def test_the_planner_takes_the_field_round_the_paper_wall(distance_path):
    from envs import CONTACT_INFO_KEYS, target_tracking_v3

    env = target_tracking_v3.parallel_env(scenario="paper_wall")
    observations, _ = env.reset(seed=500_000_000)
    robot = PotentialField.from_env(env, distance_path=distance_path)
    for _ in range(250):
        actions = {a: robot.predict(observations[a])[0] for a in env.agents}
        observations, _, _, _, infos = env.step(actions)
    x = env.layout.unpack(observations["robot_0"])["self_position"][0]
    assert sum(infos["robot_0"][key] for key in CONTACT_INFO_KEYS) == 0
    # The wall stands at x = 1.1: the geodesic attraction leads round it, the straight one
    # parks robot 0 in front of it.
    assert (x < 1.1) == (distance_path == "geodesic")
