"""The ball inside a U-shaped wall whose opening faces away from robot 0."""

from __future__ import annotations

import math

from envs.scenario import RobotStart, Scenario, Wall
from envs.scenarios import register

U_WALLS = (
    Wall(a=(-0.7, -1.5), b=(-0.7, 1.5)),
    Wall(a=(-0.7, 1.5), b=(1.0, 1.5)),
    Wall(a=(-0.7, -1.5), b=(1.0, -1.5)),
)
"""The U: its back (x = -0.7) faces robot 0, its mouth opens towards +x, wide enough for two
robots to watch the ball from 90 degrees apart."""


@register("u_trap")
def u_trap() -> Scenario:
    """Robot 0 at (-3, 0.5) behind the U's back, where the straight pull to the ball parks a
    robot against the wall; robot 1 at (2.5, -1) sees the ball through the mouth."""
    return Scenario(
        name="u_trap",
        robots=(RobotStart(x=-3.0, y=0.5, theta=0.0), RobotStart(x=2.5, y=-1.0, theta=math.pi)),
        target_start=(0.4, 0.0),
        obstacles=U_WALLS,
        time_limit_s=30.0,
    )
