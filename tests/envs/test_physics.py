"""The omni model, wheel saturation, the predictor against pymunk, walls and contacts."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from envs import CONTACT_INFO_KEYS, COST_INFO_KEYS, EnvConfig, OmniModel, RobotStart, Scenario, Wall
from envs.geometry import capsule_clearance
from envs.kinematics import RolloutConstants, RolloutPlan, integrate

MODEL = OmniModel()
PARKED = RobotStart(x=-3.3, y=2.4)
"""A second robot out of the way (see test_scenarios.py::test_team_of_n_env_runs[1])."""

commands_in_box = st.tuples(st.floats(-1.5, 1.5), st.floats(-1.5, 1.5), st.floats(-3.0, 3.0)).map(
    np.array
)


# -- kinematics ------------------------------------------------------------------------------


@settings(max_examples=50, deadline=None)
@given(commands_in_box)
def test_wheel_kinematics_round_trip(command):
    np.testing.assert_allclose(
        MODEL.command_from_wheels(MODEL.wheel_speeds(command)), command, atol=1e-12
    )


@settings(max_examples=50, deadline=None)
@given(st.tuples(st.floats(-1, 1), st.floats(-1, 1), st.floats(-1, 1)).map(np.array))
def test_action_to_command_and_back(action):
    command = MODEL.action_to_command(action)
    assert np.all(command >= MODEL.lower - 1e-12) and np.all(command <= MODEL.upper + 1e-12)
    np.testing.assert_allclose(MODEL.command_to_action(command), action, atol=1e-12)


def test_action_bounds_map_to_command_bounds():
    np.testing.assert_allclose(MODEL.action_to_command(-np.ones(3)), MODEL.control_lower)
    np.testing.assert_allclose(MODEL.action_to_command(np.ones(3)), MODEL.control_upper)
    np.testing.assert_allclose(MODEL.action_to_command(np.zeros(3)), 0.0)


@settings(max_examples=100, deadline=None)
@given(commands_in_box)
def test_saturation_keeps_direction_and_wheel_limit(command):
    saturated = MODEL.saturate(command)
    peak = np.max(np.abs(MODEL.wheel_speeds(saturated)))
    assert peak <= MODEL.max_wheel_speed_mps + 1e-9
    # Parallel and same sense: saturated = k command with 0 < k <= 1.
    norm = np.linalg.norm(command)
    if norm > 1e-9:
        scale = np.dot(saturated, command) / norm**2
        assert 0.0 < scale <= 1.0 + 1e-12
        np.testing.assert_allclose(saturated, scale * command, atol=1e-12)
    if np.max(np.abs(MODEL.wheel_speeds(command))) <= MODEL.max_wheel_speed_mps:
        np.testing.assert_allclose(saturated, command)


def test_saturation_is_active_at_full_command():
    command = np.array([1.5, 0.0, 3.0])
    assert np.max(np.abs(MODEL.wheel_speeds(command))) > MODEL.max_wheel_speed_mps
    saturated = MODEL.saturate(command)
    assert np.max(np.abs(MODEL.wheel_speeds(saturated))) == pytest.approx(MODEL.max_wheel_speed_mps)


def test_saturation_batches():
    commands = np.array([[1.5, 0.0, 3.0], [0.1, 0.1, 0.1], [-1.5, 1.5, -3.0]])
    np.testing.assert_allclose(
        MODEL.saturate(commands), np.stack([MODEL.saturate(c) for c in commands])
    )


# -- the predictor against the world ---------------------------------------------------------

OPEN = Scenario(robots=(RobotStart(x=-1.0, y=0.0, theta=0.3), PARKED), target_start=(2.5, 2.0))
ACTION = np.array([0.8, -0.3, 0.5], dtype=np.float32)


def _body_velocity(pose: np.ndarray, world_velocity: np.ndarray) -> np.ndarray:
    c, s = np.cos(pose[2]), np.sin(pose[2])
    vx, vy, omega = world_velocity
    return np.array([c * vx + s * vy, -s * vx + c * vy, omega])


def _step(env, action):
    return env.step({"robot_0": action, "robot_1": np.zeros(3, dtype=np.float32)})


def _predicted_poses(plan, model, pose, body_velocity, command):
    """The predictor's kinematics (:func:`envs.kinematics.integrate`) under one held command."""
    poses, velocities = np.empty((plan.n_steps, 3)), np.empty((plan.n_steps, 3))
    constants = RolloutConstants.build(plan, model)
    integrate(pose, body_velocity, command[None], constants, poses, velocities)
    return poses


@pytest.mark.parametrize("warmup_steps", [0, 5])
def test_rollout_one_step_matches_the_world(make_env, noise_off, pose_of, warmup_steps):
    env, observations, _ = make_env(OPEN, config=noise_off)
    for _ in range(warmup_steps):
        observations, *_ = _step(env, ACTION)
    pose = pose_of(env, observations["robot_0"])
    world_velocity = env.layout.unpack(observations["robot_0"])["self_velocity"].astype(float)
    plan = RolloutPlan.build(
        env.model, 1, 1, env.config.control_period_s, env.config.physics_substeps
    )
    command = env.model.action_to_command(ACTION.astype(np.float64))
    predicted = _predicted_poses(
        plan, env.model, pose, _body_velocity(pose, world_velocity), command
    )
    observations, _, _, _, infos = _step(env, ACTION)
    assert sum(infos["robot_0"][k] for k in CONTACT_INFO_KEYS) == 0
    actual = pose_of(env, observations["robot_0"])
    np.testing.assert_allclose(predicted[0, 0:2], actual[0:2], atol=1e-3)
    assert abs(predicted[0, 2] - actual[2]) < 1e-3


def test_rollout_ten_steps_matches_the_world(make_env, noise_off, pose_of):
    env, observations, _ = make_env(OPEN, config=noise_off)
    pose = pose_of(env, observations["robot_0"])
    plan = RolloutPlan.build(
        env.model, 10, 1, env.config.control_period_s, env.config.physics_substeps
    )
    command = env.model.action_to_command(ACTION.astype(np.float64))
    predicted = _predicted_poses(plan, env.model, pose, np.zeros(3), command)
    for k in range(10):
        observations, *_ = _step(env, ACTION)
        actual = pose_of(env, observations["robot_0"])
        np.testing.assert_allclose(
            predicted[k, 0:2], actual[0:2], atol=1e-3, err_msg=f"position after step {k + 1}"
        )
        assert abs(predicted[k, 2] - actual[2]) < 1e-3, f"heading after step {k + 1}"


def test_robot_reaches_the_commanded_speed(make_env, noise_off):
    env, _, _ = make_env(
        Scenario(robots=(RobotStart(x=-3.0, y=-2.0), PARKED), target_start=(3.0, 2.0)),
        config=noise_off,
    )
    for _ in range(25):
        _step(env, np.array([0.5, 0.0, 0.0], dtype=np.float32))
    # 1 s = 10 lag time constants: at 0.75 m/s along +x within 0.1 %.
    vx, vy, omega = env.world.robot_velocity[0]
    assert vx == pytest.approx(0.75, rel=1e-3)
    assert abs(vy) < 1e-6 and abs(omega) < 1e-6


# -- walls and contacts ----------------------------------------------------------------------

WALL = Wall(a=(0.0, -1.0), b=(0.0, 1.0), thickness_m=0.1)


def _drive_at_the_wall(make_env, action, config=None):
    """Drive robot_0 from 1 m in front of a wall for 3 s: its least clearance, contact count."""
    scenario = Scenario(
        robots=(RobotStart(x=-1.0, y=0.0), PARKED), target_start=(3.0, -2.0), obstacles=(WALL,)
    )
    env, _, _ = make_env(scenario, config=config)
    robot_obstacle = 0
    closest = np.inf
    for _ in range(75):
        _, _, _, _, infos = _step(env, np.asarray(action, dtype=np.float32))
        robot_obstacle += infos["robot_0"]["contacts_robot_obstacle"]
        assert infos["robot_1"]["contacts_robot_obstacle"] == 0
        centre = env.world.robot_pose[0, 0:2]
        # Centre to wall surface, i.e. centre distance minus the wall's half-thickness.
        closest = min(closest, float(capsule_clearance(centre, WALL.capsules())[0]))
    return closest, robot_obstacle, env


@pytest.mark.parametrize(
    "action",
    [
        pytest.param((1.0, 0.0, 0.0), id="head_on"),
        pytest.param((1.0, 0.3, 0.0), id="oblique"),
        pytest.param((0.7, -1.0, 0.0), id="glancing"),
    ],
)
def test_full_speed_into_a_wall_does_not_tunnel(make_env, action):
    closest, robot_obstacle, env = _drive_at_the_wall(make_env, action)
    radius = env.scenario.robot_radius_m
    assert robot_obstacle > 0
    # pymunk reacts once shapes overlap, so the impact may sink in by at most one substep of
    # travel at top wheel speed; the robot is then pushed back out and settles at contact.
    substep_travel = (
        env.config.robot.model.max_wheel_speed_mps
        * env.config.control_period_s
        / env.config.physics_substeps
    )
    assert closest >= radius - substep_travel, f"penetration {radius - closest:.4f} m"
    settled = float(capsule_clearance(env.world.robot_pose[0, 0:2], WALL.capsules())[0])
    assert settled >= radius - 2e-3, f"rests {radius - settled:.4f} m inside the wall"


def test_pressed_against_a_wall_the_robot_settles_at_contact(make_env):
    closest, _, env = _drive_at_the_wall(make_env, (1.0, 0.0, 0.0))
    centre = env.world.robot_pose[0, 0:2]
    settled = float(capsule_clearance(centre, WALL.capsules())[0])
    assert settled == pytest.approx(env.scenario.robot_radius_m, abs=2e-3)
    assert np.hypot(*env.world.robot_velocity[0, 0:2]) < 1e-2


def test_finer_substeps_keep_the_impact_within_a_millimetre(make_env):
    closest, _, env = _drive_at_the_wall(make_env, (1.0, 0.0, 0.0), EnvConfig(physics_substeps=8))
    assert closest >= env.scenario.robot_radius_m - 2e-3


def test_full_speed_into_the_field_boundary_does_not_tunnel(make_env):
    scenario = Scenario(robots=(RobotStart(x=2.0, y=0.0), PARKED), target_start=(0.0, -2.0))
    env, _, _ = make_env(scenario)
    contacts = 0
    for _ in range(75):
        _, _, _, _, infos = _step(env, np.array([1.0, 0.0, 0.0], dtype=np.float32))
        contacts += infos["robot_0"]["contacts_robot_obstacle"]
        # Field edge x = 4 m, boundary wall half-thickness 0.05 m.
        assert env.world.robot_pose[0, 0] <= 4.0 - 0.05 - scenario.robot_radius_m + 0.01
    assert contacts > 0


def test_no_contact_is_counted_in_the_open(make_env, actions_for):
    env, _, infos = make_env("open_field")
    for _ in range(10):
        assert all(sum(i[k] for k in CONTACT_INFO_KEYS) == 0 for i in infos.values())
        *_, infos = env.step(actions_for(env, (0.2, 0.0, 0.0)))


def test_robot_robot_contact_is_counted_for_both(make_env):
    scenario = Scenario(
        robots=(RobotStart(x=-0.6, y=1.5, theta=0.0), RobotStart(x=0.6, y=1.5, theta=np.pi)),
        target_start=(0.0, -2.0),
    )
    env, _, _ = make_env(scenario)
    counts = np.zeros(2, dtype=int)
    for _ in range(25):
        _, rewards, _, _, infos = env.step(
            {a: np.array([1.0, 0.0, 0.0], np.float32) for a in env.agents}
        )
        step_counts = [infos[a]["contacts_robot_robot"] for a in env.possible_agents]
        counts += step_counts
        assert step_counts[0] == step_counts[1]
        gap = np.hypot(*(env.world.robot_pose[0, 0:2] - env.world.robot_pose[1, 0:2]))
        # Closing at 3 m/s, discrete contact detection at 10 ms substeps: allow 2 cm.
        assert gap >= 2 * scenario.robot_radius_m - 0.02
    assert counts[0] > 0 and counts[1] > 0
    assert all(infos[a]["contacts_robot_obstacle"] == 0 for a in env.possible_agents)


def test_robot_target_contact_is_counted_and_pushes_the_ball(make_env):
    scenario = Scenario(robots=(RobotStart(x=-1.0, y=0.0), PARKED), target_start=(0.0, 0.0))
    env, _, _ = make_env(scenario)
    touches = 0
    for _ in range(50):
        _, rewards, _, _, infos = _step(env, np.array([0.5, 0.0, 0.0], dtype=np.float32))
        touches += infos["robot_0"]["contacts_robot_target"]
        for agent in env.possible_agents:
            # Reward = -(stage cost) / cost_scale - contact_penalty * contacts.
            cost = sum(infos[agent][k] for k in COST_INFO_KEYS) / env.config.reward.cost_scale
            contacts = sum(infos[agent][k] for k in CONTACT_INFO_KEYS)
            penalty = env.config.reward.contact_penalty * contacts
            assert rewards[agent] == pytest.approx(-cost - penalty, abs=1e-9)
    assert touches > 0
    assert env.world.target_xy[0] > 0.1, "the ball was not pushed"
    assert infos["robot_1"]["contacts_robot_target"] == 0
