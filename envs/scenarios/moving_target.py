"""Two robots follow a ball that goes round a rectangle at 0.5 m/s."""

from __future__ import annotations

from envs.scenario import RobotStart, Scenario, TargetMotion
from envs.scenarios import register


@register("moving_target")
def moving_target(speed_mps: float = 0.5) -> Scenario:
    return Scenario(
        name="moving_target",
        robots=(RobotStart(x=-3.0, y=-2.0, theta=0.0), RobotStart(x=3.0, y=2.0, theta=3.14159)),
        target_start=(-1.5, -1.0),
        target_motion=TargetMotion(
            kind="waypoints",
            waypoints=((1.5, -1.0), (1.5, 1.0), (-1.5, 1.0), (-1.5, -1.0)),
            speed_mps=speed_mps,
        ),
        time_limit_s=30.0,
    )
