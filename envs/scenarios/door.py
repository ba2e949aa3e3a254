"""A wall across the field with one door: the ball beyond it, through the door or away from it."""

from __future__ import annotations

import math

from envs.scenario import RobotStart, Scenario, Wall
from envs.scenarios import register

DOOR_CENTRE_Y_M = 1.2
"""Where the door sits along the wall (m)."""
DOOR_WIDTH_M = 1.4
"""The default door: 1.4 m between the jambs' axes (1.3 m clear of 0.1 m walls), for robots
0.5 m across."""
NARROW_DOOR_WIDTH_M = 1.1
"""The narrow door: 1.0 m clear, a robot in it is 0.25 m from both jambs."""
FAR_DOOR_CENTRE_Y_M = 2.0
"""The far door's centre (m): 3 m above the ball, the wall's other end on the boundary."""


def door_walls(width_m: float, centre_y_m: float = DOOR_CENTRE_Y_M) -> tuple[Wall, Wall]:
    """The wall at x = 0.5 m from the bottom boundary to the top one, with a door ``width_m``
    wide (between the jambs' axes) centred at ``centre_y_m``."""
    if not isinstance(width_m, int | float) or not 0.0 < width_m < 5.0:
        raise ValueError(f"door: width_m must be a number in (0, 5) m, got {width_m!r}")
    low, high = centre_y_m - width_m / 2, centre_y_m + width_m / 2
    if not -3.0 < low < high < 3.0:
        raise ValueError(
            f"door: a door {width_m!r} m wide centred at {centre_y_m!r} m leaves the wall"
        )
    return Wall(a=(0.5, -3.0), b=(0.5, low)), Wall(a=(0.5, high), b=(0.5, 3.0))


def _door_scenario(name: str, width_m: float) -> Scenario:
    return Scenario(
        name=name,
        robots=(
            RobotStart(x=2.5, y=-1.5, theta=math.pi),
            RobotStart(x=2.5, y=1.4, theta=math.pi),
        ),
        target_start=(-1.5, 1.0),
        obstacles=door_walls(width_m),
        time_limit_s=30.0,
    )


@register("door")
def door(width_m: float = DOOR_WIDTH_M) -> Scenario:
    """Robot 1 at (2.5, 1.4) sees the ball at (-1.5, 1.0) through the door; robot 0 at
    (2.5, -1.5) knows it only through the RTDB. Every point of the ring is beyond the wall.
    ``width_m`` is the door's width between the jambs' axes (m)."""
    return _door_scenario("door", width_m)


@register("narrow_door")
def narrow_door() -> Scenario:
    """``door`` with a door 1.1 m wide: a robot passes with 0.25 m to spare on each side,
    inside the obstacle term's reach (D_O) of both jambs at once."""
    return _door_scenario("narrow_door", NARROW_DOOR_WIDTH_M)


@register("far_door")
def far_door() -> Scenario:
    """The door (1.4 m) near the top of the wall, 3 m above the ball at (-1.5, -1.0). Robot 1
    at (-1.5, 1.5) sees the ball; robot 0 at (2.5, -1.5), on the other side, knows it only
    through the RTDB and has to go up and away from the ball to reach it. Round the nearer
    end of the wall below the ball is the boundary wall: a one-obstacle detour goes there."""
    return Scenario(
        name="far_door",
        robots=(
            RobotStart(x=2.5, y=-1.5, theta=math.pi),
            RobotStart(x=-1.5, y=1.5, theta=-math.pi / 2),
        ),
        target_start=(-1.5, -1.0),
        obstacles=door_walls(DOOR_WIDTH_M, FAR_DOOR_CENTRE_Y_M),
        time_limit_s=30.0,
    )
