"""Three robots and a still ball on an empty field."""

from __future__ import annotations

import math

from envs.scenario import RobotStart, Scenario
from envs.scenarios import register


@register("open_field")
def open_field() -> Scenario:
    return Scenario(
        name="open_field",
        robots=(
            RobotStart(x=-2.5, y=1.5, theta=0.0),
            RobotStart(x=2.5, y=1.8, theta=math.pi),
            RobotStart(x=0.5, y=-2.4, theta=math.pi / 2),
        ),
        target_start=(0.3, 0.2),
        time_limit_s=30.0,
    )
