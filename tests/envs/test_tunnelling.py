"""Substeps too coarse for the speeds are refused by name; at the bound nothing tunnels."""

from __future__ import annotations

import dataclasses
from typing import Any

import numpy as np
import pytest

import envs.env
from envs import EnvConfig, RobotStart, Scenario, TargetMotion, get_scenario, target_tracking_v3
from envs.physics import substep_problem
from envs.scenarios.paper_wall import WALL

from .conftest import unsound_state


def _bound_s(scenario: Scenario, config: EnvConfig) -> float:
    """The longest accepted substep, found by bisection on substep_problem (s)."""
    low, high = 1e-6, 10.0
    for _ in range(80):
        middle = (low + high) / 2
        trial = dataclasses.replace(config, control_period_s=middle, physics_substeps=1)
        low, high = (middle, high) if substep_problem(scenario, trial) is None else (low, middle)
    return low


@pytest.mark.parametrize(("control_period_s", "physics_substeps"), [(5.0, 4), (0.2, 1), (0.05, 1)])
def test_coarse_substeps_are_refused_naming_the_fields(control_period_s, physics_substeps):
    config = EnvConfig(control_period_s=control_period_s, physics_substeps=physics_substeps)
    for scenario in ("paper_wall", "open_field"):
        with pytest.raises(ValueError, match=r"control_period_s / EnvConfig\.physics_substeps"):
            target_tracking_v3.parallel_env(scenario=scenario, config=config)


def test_every_registered_scenario_is_accepted_with_the_default_config():
    for name in ("paper_wall", "open_field", "moving_target", "moving_obstacles", "cluttered"):
        assert substep_problem(get_scenario(name), EnvConfig()) is None


def test_a_scripted_ball_too_fast_for_the_substep_is_refused_naming_its_motion():
    scenario = Scenario(
        robots=(RobotStart(x=-2.0, y=0.0),),
        target_motion=TargetMotion(kind="constant_velocity", velocity_mps=(40.0, 0.0)),
    )
    with pytest.raises(ValueError, match="Scenario.target_motion"):
        target_tracking_v3.parallel_env(scenario=scenario)


def test_a_thin_obstacle_limits_the_substep_and_is_named():
    scenario = dataclasses.replace(
        get_scenario("paper_wall"), obstacles=(dataclasses.replace(WALL, thickness_m=0.01),)
    )
    with pytest.raises(ValueError, match=r"Scenario.obstacles\[0\]"):
        target_tracking_v3.parallel_env(scenario=scenario)


def _crosses_wall(before: np.ndarray, after: np.ndarray) -> bool:
    """Whether the segment from ``before`` to ``after`` passes through the wall's line segment."""
    a, b = np.asarray(WALL.a), np.asarray(WALL.b)

    def side(o, u, v):
        return (u[0] - o[0]) * (v[1] - o[1]) - (u[1] - o[1]) * (v[0] - o[0])

    return bool(
        side(a, b, before) * side(a, b, after) < 0
        and side(before, after, a) * side(before, after, b) < 0
    )


def _flat_out_on_paper_wall(substep_factor: float) -> tuple[Any, float]:
    """paper_wall with a substep ``substep_factor`` times the bound, reset; and the bound (s)."""
    scenario = get_scenario("paper_wall", time_limit_s=3600.0)
    bound = _bound_s(scenario, EnvConfig())
    config = EnvConfig(control_period_s=bound * substep_factor, physics_substeps=1)
    env = target_tracking_v3.parallel_env(scenario=scenario, config=config)
    env.reset(seed=0)
    return env, bound


def test_far_beyond_the_bound_the_same_drive_does_tunnel(monkeypatch):
    """The check below can fail: with the refusal lifted, 8 x the bound lets robots through."""
    monkeypatch.setattr(envs.env, "substep_problem", lambda scenario, config: None)
    env, _ = _flat_out_on_paper_wall(8.0)
    rng = np.random.default_rng(0)
    problems = []
    for step in range(1000):
        if step % 40 == 0:
            held = {a: rng.choice([-1.0, 1.0], size=3).astype(np.float32) for a in env.agents}
        env.step(held)
        problems.append(unsound_state(env))
    assert any(problems)


def test_at_the_bound_robots_driven_flat_out_never_leave_the_field_or_cross_the_wall():
    env, bound = _flat_out_on_paper_wall(1.0)
    scenario = env.scenario
    assert substep_problem(scenario, EnvConfig(control_period_s=bound * 1.01, physics_substeps=1))
    rng = np.random.default_rng(0)
    before = env.world.robot_pose[:, 0:2].copy()
    contacts = 0
    for step in range(3000):
        if step % 40 == 0:
            # Flat out in a random direction, held long enough to reach a wall.
            held = {a: rng.choice([-1.0, 1.0], size=3).astype(np.float32) for a in env.agents}
        *_, infos = env.step(held)
        contacts += sum(info["contacts_robot_obstacle"] for info in infos.values())
        after = env.world.robot_pose[:, 0:2].copy()
        assert unsound_state(env) is None, f"step {step}: {unsound_state(env)}"
        for i in range(env.n_robots):
            assert not _crosses_wall(before[i], after[i]), f"robot_{i} crossed the wall at {step}"
        before = after
    assert contacts > 100, "the test must drive robots into obstacles"


def test_at_the_bound_a_fast_kicked_ball_stays_in_the_field():
    scenario = Scenario(
        robots=(RobotStart(x=-3.0, y=-2.0),),
        target_start=(0.0, 0.0),
        target_motion=TargetMotion(kind="kicked", velocity_mps=(6.0, 4.5)),
        target_radius_m=0.05,
        time_limit_s=3600.0,
    )
    config = EnvConfig(control_period_s=_bound_s(scenario, EnvConfig()), physics_substeps=1)
    env = target_tracking_v3.parallel_env(scenario=scenario, config=config)
    env.reset(seed=0)
    still = {"robot_0": np.zeros(3, dtype=np.float32)}
    for step in range(1000):
        env.step(still)
        assert unsound_state(env) is None, f"step {step}: {unsound_state(env)}"
