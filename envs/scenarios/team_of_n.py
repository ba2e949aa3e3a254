"""N robots (1 to 8) start on a circle around a still ball."""

from __future__ import annotations

import math

from envs.scenario import RobotStart, Scenario
from envs.scenarios import register

MAX_ROBOTS = 8


@register("team_of_n")
def team_of_n(n_robots: int = 4) -> Scenario:
    if not isinstance(n_robots, int) or not 1 <= n_robots <= MAX_ROBOTS:
        raise ValueError(
            f"team_of_n: n_robots must be an integer in [1, {MAX_ROBOTS}], got {n_robots!r}"
        )
    robots = []
    for i in range(n_robots):
        # Uneven angles so the team has to spread itself around the ball.
        angle = 0.3 + i * (1.6 * math.pi / max(n_robots, 1)) / 1.3
        robots.append(
            RobotStart(x=2.5 * math.cos(angle), y=2.5 * math.sin(angle), theta=angle + math.pi)
        )
    return Scenario(
        name="team_of_n",
        robots=tuple(robots),
        target_start=(0.0, 0.0),
        time_limit_s=30.0,
    )
