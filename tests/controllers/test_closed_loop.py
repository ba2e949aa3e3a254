"""Closed-loop kinematic checks: NMPFC robots solve the paper's wall and an open field.

A small pure-numpy world: every robot follows :func:`tests.oracles.rollout` for one period
with its NMPFC command, the target is static, and information is perfect (each robot's
observation is built from the true state with ``layout.pack``, mates seen with zero age). Each
robot's row of the batched ``predict`` sees only its own observation, so the team is
decentralised as in the paper. The physics world adds contacts and sensing on top; this checks
the controller's own behaviour.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
import pytest
from numpy.typing import NDArray

from controllers import NMPFC, NMPFCConfig
from envs.config import EnvConfig
from envs.geometry import capsule_clearance
from envs.kinematics import RolloutPlan
from envs.layout import ObservationLayout
from envs.plant import Plant
from envs.scenarios import get_scenario
from envs.sensing import NoiseModel
from tests import oracles
from train.metrics import covariance_efficiency

PLANT = Plant.of(EnvConfig(), get_scenario("paper_wall"))
"""The default world, stated: the controllers take no default of their own."""

RADIUS_M = 0.25
D_VAL_M = 1.0


@dataclass
class Run:
    """Trajectories and the closest approaches of one closed-loop run."""

    poses: NDArray[np.float64]
    """``(steps + 1, N, 3)`` world poses."""
    min_obstacle_clearance_m: float
    min_mate_clearance_m: float
    target: NDArray[np.float64]


def simulate(
    layout: ObservationLayout,
    make_observation: Callable[..., NDArray[np.float32]],
    scenario_name: str,
    steps: int,
    **config: object,
) -> Run:
    """Run the scenario's robots under one NMPFC (a row each) for ``steps`` periods."""
    scenario = get_scenario(scenario_name)
    controller = NMPFC(NMPFCConfig(**config), PLANT, layout)  # type: ignore[arg-type]
    model = controller.plant.model
    plan = RolloutPlan.build(
        model, 1, 1, controller.plant.control_period_s, controller.plant.physics_substeps
    )
    poses = np.array([[r.x, r.y, r.theta] for r in scenario.robots])
    n = len(poses)
    body = np.zeros((n, 3))
    last = np.zeros((n, 3))
    target = np.asarray(scenario.target_start)
    capsules = scenario.static_capsules()
    history = [poses]
    min_obstacle, min_mate = np.inf, np.inf
    for _ in range(steps):
        observations = []
        for i in range(n):
            c, s = math.cos(poses[i, 2]), math.sin(poses[i, 2])
            world_velocity = (
                c * body[i, 0] - s * body[i, 1],
                s * body[i, 0] + c * body[i, 1],
                body[i, 2],
            )
            others = [j for j in range(n) if j != i]
            mate_velocities = [
                (
                    math.cos(poses[j, 2]) * body[j, 0] - math.sin(poses[j, 2]) * body[j, 1],
                    math.sin(poses[j, 2]) * body[j, 0] + math.cos(poses[j, 2]) * body[j, 1],
                )
                for j in others
            ]
            observations.append(
                make_observation(
                    position=poses[i, :2],
                    heading=poses[i, 2],
                    velocity=world_velocity,
                    last_action=last[i],
                    target=target,
                    mates=poses[others, :2],
                    mate_velocities=mate_velocities,
                    capsules=capsules,
                    robot_radius_m=RADIUS_M,
                )
            )
        actions, _ = controller.predict(np.stack(observations))
        commands = model.action_to_command(actions.astype(np.float64))
        next_poses, next_body = oracles.rollout(plan, model, poses, body, commands[:, None, :])
        poses, body, last = next_poses[:, 0], next_body[:, 0], actions.astype(np.float64)
        history.append(poses)
        min_obstacle = min(
            min_obstacle, float(capsule_clearance(poses[:, :2], capsules, RADIUS_M).min())
        )
        gaps = np.hypot(*np.moveaxis(poses[:, None, :2] - poses[None, :, :2], -1, 0))
        min_mate = min(min_mate, float((gaps + 99 * np.eye(n)).min() - 2 * RADIUS_M))
    assert controller.stats.fallbacks == 0
    return Run(np.stack(history), min_obstacle, min_mate, target)


def assert_converged(run: Run) -> None:
    """DESIGN section 6: within 0.15 m of D_val, covariance efficiency at least 0.95."""
    final = run.poses[-1]
    delta = final[:, :2] - run.target
    distance = np.hypot(*delta.T)
    np.testing.assert_array_less(np.abs(distance - D_VAL_M), 0.15)
    efficiency = covariance_efficiency(distance, np.arctan2(delta[:, 1], delta[:, 0]), NoiseModel())
    assert efficiency >= 0.95, efficiency


@pytest.mark.parametrize("distance_path", ["geodesic", "detour"])
def test_paper_wall_robot_one_rounds_the_wall_without_contact(
    layout, make_observation, distance_path
):
    run = simulate(layout, make_observation, "paper_wall", steps=250, distance_path=distance_path)
    robot_one = run.poses[:, 0]
    assert robot_one[-1, 0] < 1.1 - RADIUS_M, "robot 1 must end on the ball's side of the wall"
    assert robot_one[:, 1].min() < -0.55 - RADIUS_M, "it goes round the lower, nearer end"
    assert run.min_obstacle_clearance_m > 0.1
    assert run.min_mate_clearance_m > 0.1
    assert_converged(run)


def test_with_the_straight_distance_the_wall_traps_robot_one(layout, make_observation):
    # Why the planner exists: the straight pull and the wall's push balance in front of it.
    run = simulate(layout, make_observation, "paper_wall", steps=100, distance_path="straight")
    assert run.poses[-1, 0, 0] > 1.1
    assert run.min_obstacle_clearance_m > 0.0


def test_open_field_team_spreads_round_the_target(layout, make_observation):
    run = simulate(layout, make_observation, "open_field", steps=250)
    assert run.min_obstacle_clearance_m > 0.1
    assert run.min_mate_clearance_m > 0.1
    assert_converged(run)
