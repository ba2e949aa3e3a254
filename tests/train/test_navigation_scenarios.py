"""The expert solves the navigation scenarios: round a U, into an L's corner, through a door
(also one far from the ball, and one the robots pass one after the other), through a maze drawn
from the reset seed, and after a search for a ball nobody sees at the start.

One validation seed each in the default run; five under ``-m slow``. The README's table reports
held-out seeds (1000 + k). The maze and the narrow door joined when the expert's defaults of
2026-12-24 solved them (20 of 20 validation seeds each, the README's navigation section).
"""

from __future__ import annotations

import numpy as np
import pytest

from controllers import NMPFC
from envs import target_tracking_v3
from envs.scenarios import get_scenario
from train.evaluation import EvaluateArgs, evaluate

SCENARIOS = ("u_trap", "l_corner", "door", "far_door", "narrow_door", "maze", "lost_ball")
VALIDATION_SEED = 500_000_000


def _success(scenario: str, episodes: int, seed: int = VALIDATION_SEED) -> dict:
    return evaluate(
        EvaluateArgs(
            policy="nmpfc",
            scenario=scenario,
            start_jitter_m=0.3,
            episodes=episodes,
            seed=seed,
            progress=False,
        )
    )


@pytest.mark.parametrize("scenario", SCENARIOS)
def test_the_expert_solves_the_navigation_scenario(scenario: str) -> None:
    result = _success(scenario, episodes=1)
    assert result["success_rate"] == 1.0, result["failed_seeds"]
    assert result["episodes_with_contact"] == 0


@pytest.mark.slow
@pytest.mark.parametrize("scenario", SCENARIOS)
def test_the_expert_solves_the_navigation_scenario_on_more_seeds(scenario: str) -> None:
    result = _success(scenario, episodes=5, seed=VALIDATION_SEED + 1)
    assert result["success_rate"] == 1.0, result["failed_seeds"]
    assert result["episodes_with_contact"] == 0


@pytest.mark.parametrize("scenario", ["u_trap", "l_corner", "far_door"])
def test_with_the_one_obstacle_detour_the_robot_behind_the_wall_parks(scenario: str) -> None:
    """What the planner is for: the detour rounds the nearer end of the wall nearest the ball,
    which for a U or an L is where it meets the next wall, and beside the far door is where the
    wall meets the boundary."""
    env = target_tracking_v3.parallel_env(scenario=get_scenario(scenario))
    observations, _ = env.reset(seed=VALIDATION_SEED)
    controllers = {a: NMPFC.from_env(env, distance_path="detour") for a in env.possible_agents}
    seen = False
    while env.agents:
        actions = {a: controllers[a].predict(observations[a])[0] for a in env.agents}
        observations, _, _, _, infos = env.step(actions)
        seen |= bool(env.layout.unpack(observations["robot_0"])["target_visible"][0] > 0.5)
    assert not seen, "robot 0 never sees the ball itself"


def test_lost_ball_nobody_sees_the_ball_at_the_start() -> None:
    env = target_tracking_v3.parallel_env(scenario=get_scenario("lost_ball", start_jitter_m=0.3))
    for seed in range(5):
        observations, _ = env.reset(seed=VALIDATION_SEED + seed)
        known = [env.layout.unpack(o)["target_known"][0] for o in observations.values()]
        assert np.all(np.asarray(known) == 0.0)
