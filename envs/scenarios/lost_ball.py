"""Nobody sees the ball at the start: it is beyond every camera's range, past a wall."""

from __future__ import annotations

from envs.scenario import RobotStart, Scenario, Wall
from envs.scenarios import register


@register("lost_ball")
def lost_ball() -> Scenario:
    """Both robots at the left end of the field, the ball at (3.3, 0), more than the camera's
    5 m from either even with 0.3 m of start jitter, a wall in front of it: the team must
    search before it can track."""
    return Scenario(
        name="lost_ball",
        robots=(RobotStart(x=-3.2, y=-2.2, theta=0.0), RobotStart(x=-3.2, y=2.2, theta=0.0)),
        target_start=(3.3, 0.0),
        obstacles=(Wall(a=(1.8, -1.2), b=(1.8, 1.2)),),
        time_limit_s=30.0,
    )
