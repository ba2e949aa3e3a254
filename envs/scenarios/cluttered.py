"""Three robots and a ball among discs drawn afresh from every reset seed."""

from __future__ import annotations

import math

from envs.scenario import RandomObstacles, RobotStart, Scenario
from envs.scenarios import register


@register("cluttered")
def cluttered(n_obstacles: int = 6) -> Scenario:
    return Scenario(
        name="cluttered",
        robots=(
            RobotStart(x=-3.2, y=-2.2, theta=0.0),
            RobotStart(x=3.2, y=-2.2, theta=math.pi),
            RobotStart(x=0.0, y=2.4, theta=-math.pi / 2),
        ),
        target_start=(0.0, 0.0),
        random_obstacles=RandomObstacles(count=n_obstacles),
        time_limit_s=30.0,
    )
