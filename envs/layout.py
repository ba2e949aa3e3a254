"""The observation layout: named slices of each robot's flat float32 observation.

Controllers and learners read observations through :class:`ObservationLayout` (``layout.unpack``
or ``layout.slices[name]``), never by raw index. All positions are relative to the observing
robot and expressed in the world frame (x right, y up); velocities are world-frame too.

=================== ====================== ===============================================
name                shape                  meaning (units)
=================== ====================== ===============================================
self_position       (2,)                   own x, y in the world (m)
self_heading        (2,)                   cos(theta), sin(theta)
self_velocity       (3,)                   own vx, vy (m/s, world), omega (rad/s)
last_action         (3,)                   the normalised action applied last step, [-1, 1]
mate_mask           (M,)                   1 where the mate slot holds a teammate known via RTDB
mate_position       (M, 2)                 mate x, y minus own x, y (m)
mate_velocity       (M, 2)                 mate vx, vy (m/s)
mate_heading        (M, 2)                 mate cos(theta), sin(theta)
mate_age            (M,)                   age of the RTDB entry (s)
target_known        (1,)                   1 once the CTE has a track of the target
target_position     (2,)                   CTE estimate minus own position (m)
target_velocity     (2,)                   CTE velocity estimate (m/s)
target_covariance   (3,)                   CTE position covariance: var_x, cov_xy, var_y (m^2)
target_visible      (1,)                   1 if this robot's camera sees the target now
target_unseen_time  (1,)                   time since anyone's observation was fused (s, capped)
obstacle_mask       (K,)                   1 where the obstacle slot holds a capsule
obstacle_capsule    (K, 5)                 ax, ay, bx, by relative to own position (m), radius
obstacle_velocity   (K, 2)                 capsule velocity (m/s; zero for static ones)
=================== ====================== ===============================================

``M = max_team_size - 1`` mate slots are ordered by agent index, skipping the observer;
``K = max_obstacles_observed`` obstacle slots hold the nearest capsules by clearance, nearest
first. Unused slots are zero with mask 0.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
from numpy.typing import NDArray

from envs.geometry import CAPSULE_WIDTH


@dataclass(frozen=True)
class ObservationLayout:
    """Named slices of the flat observation for a team of at most ``max_team_size`` robots."""

    max_team_size: int
    max_obstacles: int
    shapes: dict[str, tuple[int, ...]] = field(init=False, repr=False)
    slices: dict[str, slice] = field(init=False, repr=False)
    size: int = field(init=False)

    def __post_init__(self) -> None:
        if self.max_team_size < 1 or self.max_obstacles < 1:
            raise ValueError("ObservationLayout needs max_team_size >= 1 and max_obstacles >= 1")
        m, k = self.max_team_size - 1, self.max_obstacles
        shapes: dict[str, tuple[int, ...]] = {
            "self_position": (2,),
            "self_heading": (2,),
            "self_velocity": (3,),
            "last_action": (3,),
            "mate_mask": (m,),
            "mate_position": (m, 2),
            "mate_velocity": (m, 2),
            "mate_heading": (m, 2),
            "mate_age": (m,),
            "target_known": (1,),
            "target_position": (2,),
            "target_velocity": (2,),
            "target_covariance": (3,),
            "target_visible": (1,),
            "target_unseen_time": (1,),
            "obstacle_mask": (k,),
            "obstacle_capsule": (k, CAPSULE_WIDTH),
            "obstacle_velocity": (k, 2),
        }
        slices, start = {}, 0
        for name, shape in shapes.items():
            n = int(np.prod(shape))
            slices[name] = slice(start, start + n)
            start += n
        object.__setattr__(self, "shapes", shapes)
        object.__setattr__(self, "slices", slices)
        object.__setattr__(self, "size", start)

    @property
    def n_mates(self) -> int:
        return self.max_team_size - 1

    def unpack(self, observation: NDArray[np.floating]) -> dict[str, NDArray[np.floating]]:
        """Split observations ``(..., size)`` into named arrays ``(..., *shape)`` (views)."""
        obs = np.asarray(observation)
        if obs.shape[-1] != self.size:
            raise ValueError(
                f"observation has {obs.shape[-1]} entries, this layout expects {self.size} "
                f"(max_team_size={self.max_team_size}, max_obstacles={self.max_obstacles})"
            )
        lead = obs.shape[:-1]
        return {
            name: obs[..., self.slices[name]].reshape(*lead, *shape)
            for name, shape in self.shapes.items()
        }

    def pack(self, fields: dict[str, NDArray[np.floating]], out: NDArray[np.float32]) -> None:
        """Write named arrays into ``out`` (``(size,)``); missing names are left as they are."""
        for name, value in fields.items():
            out[self.slices[name]] = np.asarray(value).reshape(-1)
