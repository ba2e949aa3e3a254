"""A wall across the field with one door; the ball on the far side from both robots."""

from __future__ import annotations

import math

from envs.scenario import RobotStart, Scenario, Wall
from envs.scenarios import register

DOOR_Y_M = (0.5, 1.9)
"""The door's edges along the wall (m): 1.4 m wide, for robots 0.5 m across. Narrower doors are
a local minimum of the cost itself: a robot in a door 1.1 m wide is 0.25 m clear of both jambs,
so the obstacle term (D_O = 0.5 m) costs it 500 a step, more than the distance term gains by
going through (README, results)."""

DOOR_WALLS = (
    Wall(a=(0.5, -3.0), b=(0.5, DOOR_Y_M[0])),
    Wall(a=(0.5, DOOR_Y_M[1]), b=(0.5, 3.0)),
)


@register("door")
def door() -> Scenario:
    """Robot 1 at (2.5, 1.4) sees the ball at (-1.5, 1.0) through the door; robot 0 at
    (2.5, -1.5) knows it only through the RTDB. Every point of the ring is beyond the wall."""
    return Scenario(
        name="door",
        robots=(
            RobotStart(x=2.5, y=-1.5, theta=math.pi),
            RobotStart(x=2.5, y=1.4, theta=math.pi),
        ),
        target_start=(-1.5, 1.0),
        obstacles=DOOR_WALLS,
        time_limit_s=30.0,
    )
