"""The ball in the inner corner of an L-shaped wall, the corner towards robot 0."""

from __future__ import annotations

import math

from envs.scenario import RobotStart, Scenario, Wall
from envs.scenarios import register

L_WALLS = (
    Wall(a=(-0.5, -1.5), b=(-0.5, 1.0)),
    Wall(a=(-0.5, -1.5), b=(2.0, -1.5)),
)
"""The L: its corner at (-0.5, -1.5) points at robot 0, its inside opens up and to the right."""


@register("l_corner")
def l_corner() -> Scenario:
    """Robot 0 at (-2.5, -2.3) outside the corner, robot 1 at (2.5, 1.5) in the open; the ball
    0.8 m from both arms of the L."""
    return Scenario(
        name="l_corner",
        robots=(
            RobotStart(x=-2.5, y=-2.3, theta=0.0),
            RobotStart(x=2.5, y=1.5, theta=math.pi),
        ),
        target_start=(0.3, -0.7),
        obstacles=L_WALLS,
        time_limit_s=30.0,
    )
