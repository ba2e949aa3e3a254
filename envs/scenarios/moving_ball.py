"""A ball that keeps moving, at up to 0.8 m/s, followed by a team of 2 to 4 robots.

``ball_waypoints`` sends the ball round a figure eight through the middle of the field (16
waypoints, so it turns both ways and never stops);
``ball_random_walk`` lets it wander (random accelerations, drawn from the reset seed) inside a
box that leaves room for the team's ring between the ball and the boundary walls.
"""

from __future__ import annotations

import math

from envs.scenario import RobotStart, Scenario, TargetMotion
from envs.scenarios import register

STARTS = (
    RobotStart(x=-3.2, y=2.2, theta=-0.8),
    RobotStart(x=3.0, y=2.2, theta=-2.4),
    RobotStart(x=3.0, y=-2.3, theta=2.4),
    RobotStart(x=-3.2, y=-2.3, theta=0.8),
)
BALL_BOX_M = (2.2, 1.2)
"""Half sizes of the region the ball stays in (m): a 1 m ring plus a robot fits outside it."""
FIGURE_EIGHT = tuple(
    (
        round(BALL_BOX_M[0] * math.cos(2 * math.pi * k / 16), 3),
        round(BALL_BOX_M[1] * math.sin(4 * math.pi * k / 16), 3),
    )
    for k in range(16)
)
"""Waypoints of the figure eight (m)."""


def _team(n_robots: int, name: str) -> tuple[RobotStart, ...]:
    if not isinstance(n_robots, int) or not 2 <= n_robots <= len(STARTS):
        raise ValueError(
            f"{name}: n_robots must be an integer in [2, {len(STARTS)}], got {n_robots!r}"
        )
    return STARTS[:n_robots]


@register("ball_waypoints")
def ball_waypoints(n_robots: int = 3, speed_mps: float = 0.8) -> Scenario:
    return Scenario(
        name="ball_waypoints",
        robots=_team(n_robots, "ball_waypoints"),
        target_start=FIGURE_EIGHT[0],
        target_motion=TargetMotion(
            kind="waypoints",
            waypoints=FIGURE_EIGHT[1:] + FIGURE_EIGHT[:1],
            speed_mps=speed_mps,
        ),
        time_limit_s=30.0,
    )


@register("ball_random_walk")
def ball_random_walk(n_robots: int = 3, max_speed_mps: float = 0.8) -> Scenario:
    return Scenario(
        name="ball_random_walk",
        robots=_team(n_robots, "ball_random_walk"),
        target_start=(0.0, 0.0),
        target_motion=TargetMotion(
            kind="random_walk",
            velocity_mps=(0.4, 0.2),
            accel_std_mps2=1.0,
            max_speed_mps=max_speed_mps,
            bounce_half_extent_m=BALL_BOX_M,
        ),
        time_limit_s=30.0,
    )
