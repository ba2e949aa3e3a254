"""Search for a target nobody has a track of: each robot's next goal, from what it knows.

When the CTE has no track (``target_known == 0``, for example because the ball is out of every
camera's range or behind walls for everyone at the start), tracking has nothing to act on. The
team searches instead:

1. A robot that had a track goes to its last estimate first.
2. Then the team covers the field along a lattice of waypoints ``spacing_m`` apart. The field is
   split between the robots without talking: a robot takes the waypoints it is nearest to among
   the team, by the mates' positions in its RTDB entries (a Voronoi split), nearest first. When
   its own share is visited it helps with the rest, and when everything is visited it starts
   again.
3. A waypoint is visited once the robot comes within ``reached_m`` of it.

The controller drives to each goal with its own cost (the distance term along the planner's
path, the avoidance terms), so searching keeps the same clearances as tracking; as soon as
anyone sees the target the RTDB gives everyone a track and tracking takes over.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from envs.geometry import capsule_clearance


@dataclass(frozen=True, kw_only=True)
class SearchConfig:
    """The search's lattice and what counts as visited (the field it covers is the plant's:
    :class:`envs.plant.Plant`)."""

    spacing_m: float = 2.0
    """Distance between the lattice's waypoints (m)."""
    reached_m: float = 1.3
    """A goal counts as visited within this distance of the robot (m)."""

    def __post_init__(self) -> None:
        for name in ("spacing_m", "reached_m"):
            value = getattr(self, name)
            if not isinstance(value, int | float) or not math.isfinite(value) or value <= 0:
                raise ValueError(f"SearchConfig.{name} must be a positive number, got {value!r}")

    def waypoints(self, field_width_m: float, field_height_m: float) -> NDArray[np.float64]:
        """``(W, 2)`` the lattice's waypoints, cell centres of a field of the given size centred
        on the origin (world frame, m)."""
        nx = max(1, int(round(field_width_m / self.spacing_m)))
        ny = max(1, int(round(field_height_m / self.spacing_m)))
        xs = (np.arange(nx) + 0.5) * field_width_m / nx - field_width_m / 2
        ys = (np.arange(ny) + 0.5) * field_height_m / ny - field_height_m / 2
        grid = np.stack(np.meshgrid(xs, ys), axis=-1)
        return grid.reshape(-1, 2)


class SearchMemory:
    """Each robot's search state: its last estimate of the target and the waypoints visited.

    Args:
        config: the lattice.
        size: robots (rows) served.
        robot_radius_m: waypoints this close to a known obstacle are skipped (m).
        field_size_m: ``(width, height)`` of the field to cover, centred on the origin (m).
    """

    def __init__(
        self,
        config: SearchConfig,
        size: int,
        robot_radius_m: float,
        field_size_m: tuple[float, float],
    ) -> None:
        self.config = config
        self.robot_radius_m = robot_radius_m
        self.waypoints = config.waypoints(*field_size_m)
        self.last_estimate = np.full((size, 2), np.nan)
        self.visited = np.zeros((size, len(self.waypoints)), dtype=bool)

    @property
    def size(self) -> int:
        return int(self.last_estimate.shape[0])

    def forget(self, rows: NDArray[np.bool_]) -> None:
        """Start the given rows afresh (a new episode)."""
        self.last_estimate[rows] = np.nan
        self.visited[rows] = False

    def goals(
        self,
        self_xy: NDArray[np.float64],
        known: NDArray[np.bool_],
        target_xy: NDArray[np.float64],
        mates_xy: NDArray[np.float64],
        mate_mask: NDArray[np.bool_],
        capsules: NDArray[np.float64],
        capsule_mask: NDArray[np.bool_],
    ) -> NDArray[np.float64]:
        """Update the memory and return each row's search goal ``(B, 2)`` relative to the robot
        (NaN where the target is known).

        Args:
            self_xy: ``(B, 2)`` the robots' world positions (m).
            known: ``(B,)`` whether each robot's CTE has a track.
            target_xy: ``(B, 2)`` the track relative to the robot, where known (m).
            mates_xy: ``(B, M, 2)`` mates relative to the robot (m).
            mate_mask: ``(B, M)`` real mate slots.
            capsules: ``(B, K, 5)`` obstacles relative to the robot (m).
            capsule_mask: ``(B, K)`` real obstacle slots.
        """
        reached = self.config.reached_m
        goals = np.full((self.size, 2), np.nan)
        for b in range(self.size):
            if known[b]:
                self.last_estimate[b] = self_xy[b] + target_xy[b]
                continue
            last = self.last_estimate[b]
            if np.all(np.isfinite(last)):
                if np.hypot(*(last - self_xy[b])) > reached:
                    goals[b] = last - self_xy[b]
                    continue
                self.last_estimate[b] = np.nan
            relative = self.waypoints - self_xy[b]
            distance = np.hypot(relative[:, 0], relative[:, 1])
            self.visited[b] |= distance <= reached
            caps = capsules[b][capsule_mask[b]]
            if len(caps):
                blocked = capsule_clearance(relative, caps, self.robot_radius_m).min(axis=-1) < 0
                self.visited[b] |= blocked
            if self.visited[b].all():
                self.visited[b] = distance <= reached
            mates = mates_xy[b][mate_mask[b]]
            if len(mates):
                to_mates = np.hypot(
                    relative[:, None, 0] - mates[None, :, 0],
                    relative[:, None, 1] - mates[None, :, 1],
                )
                mine = distance <= to_mates.min(axis=1)
            else:
                mine = np.ones(len(distance), dtype=bool)
            open_ = ~self.visited[b]
            choice = open_ & mine if np.any(open_ & mine) else open_
            if not choice.any():
                continue
            goals[b] = relative[int(np.argmin(np.where(choice, distance, np.inf)))]
        return goals
