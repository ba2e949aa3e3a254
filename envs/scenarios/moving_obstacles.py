"""Two robots track a still ball while two pillars sweep across the field."""

from __future__ import annotations

import math

from envs.scenario import MovingObstacle, RobotStart, Scenario
from envs.scenarios import register


@register("moving_obstacles")
def moving_obstacles() -> Scenario:
    return Scenario(
        name="moving_obstacles",
        robots=(RobotStart(x=-3.0, y=0.5, theta=0.0), RobotStart(x=3.0, y=-0.5, theta=math.pi)),
        target_start=(0.0, 0.0),
        moving_obstacles=(
            MovingObstacle(radius_m=0.2, path=((-1.5, -2.4), (-1.5, 2.4)), speed_mps=0.4),
            MovingObstacle(radius_m=0.2, path=((1.5, 2.4), (1.5, -2.4)), speed_mps=0.4),
        ),
        time_limit_s=30.0,
    )
