"""The paper's experiment (section 5, fig. 4): an I-shaped wall hides the ball from robot 1."""

from __future__ import annotations

import math

from envs.scenario import RobotStart, Scenario, Wall
from envs.scenarios import register

WALL = Wall(a=(1.1, -0.55), b=(1.1, 0.85), thickness_m=0.1)
"""The I-shaped wall between robot 1 and the ball. Its lower end is nearer the robots' line, as in
the paper's fig. 4, so going round below is the short way."""


@register("paper_wall")
def paper_wall() -> Scenario:
    """Robot 1 at (2.2, -0.2) behind the wall, robot 2 at (-1.5, -0.2) in the open, ball at
    (0, -0.2): robot 1 first knows the ball only through robot 2 and the RTDB."""
    return Scenario(
        name="paper_wall",
        robots=(RobotStart(x=2.2, y=-0.2, theta=math.pi), RobotStart(x=-1.5, y=-0.2, theta=0.0)),
        target_start=(0.0, -0.2),
        obstacles=(WALL,),
        time_limit_s=30.0,
    )
