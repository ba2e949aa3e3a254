"""The plant: one description of the world, built from EnvConfig and Scenario."""

from __future__ import annotations

import dataclasses

import numpy as np

from envs import EnvConfig, Plant, get_scenario, target_tracking_v3
from envs.config import RobotConfig
from envs.kinematics import OmniModel


def test_the_plant_is_the_env_s_world():
    model = OmniModel(lag_tau_s=0.2)
    config = EnvConfig(control_period_s=0.05, physics_substeps=5, robot=RobotConfig(model=model))
    scenario = dataclasses.replace(get_scenario("open_field"), robot_radius_m=0.2)
    env = target_tracking_v3.parallel_env(scenario=scenario, config=config)
    plant = Plant.from_env(env)
    assert plant == Plant.of(config, scenario)
    assert (plant.control_period_s, plant.physics_substeps, plant.robot_radius_m) == (0.05, 5, 0.2)
    assert plant.model is model and plant.noise is config.sensor.noise


def test_start_sampling_is_the_scenario_s_and_follows_the_seed():
    scenario = get_scenario("paper_wall", start_jitter_m=0.3)
    first = scenario.draw_start(np.random.default_rng(3))
    again = scenario.draw_start(np.random.default_rng(3))
    np.testing.assert_array_equal(first[0], again[0])
    base = np.array([[r.x, r.y] for r in scenario.robots])
    moved = np.hypot(*(first[0] - base).T)
    assert np.all(moved <= 0.3) and np.all(moved > 0)
    exact = get_scenario("paper_wall").draw_start(np.random.default_rng(3))
    np.testing.assert_array_equal(exact[0], base)
