"""The global state: the true world, flat and fixed-size, for centralised critics.

``env.state()`` (PettingZoo's global state) is what no robot can observe: the true poses and
velocities of every robot, the true ball, every obstacle capsule and the clock. It is meant for
a centralised critic (MAPPO) or for logging, never for a policy that must run on a robot. It is
read through :class:`StateLayout` (``env.state_layout.unpack(state)``), like the observation.

=================== ====================== ===============================================
name                shape                  meaning (units)
=================== ====================== ===============================================
robot_mask          (R,)                   1 where the slot holds a robot of the team
robot_active        (R,)                   1 while that robot's episode runs
robot_position      (R, 2)                 x, y in the world (m)
robot_heading       (R, 2)                 cos(theta), sin(theta)
robot_velocity      (R, 3)                 vx, vy (m/s, world), omega (rad/s)
target_position     (2,)                   ball x, y in the world (m)
target_velocity     (2,)                   ball vx, vy (m/s)
obstacle_mask       (K,)                   1 where the slot holds a capsule
obstacle_capsule    (K, 5)                 ax, ay, bx, by in the world (m), radius (m)
obstacle_velocity   (K, 2)                 capsule velocity (m/s; zero for static ones)
time                (2,)                   time since reset, time left until truncation (s)
=================== ====================== ===============================================

``R = max_team_size`` robot slots in agent order; ``K = max_obstacles_in_state`` capsule slots
in the world's order (scenario obstacles, boundary walls, random discs, moving obstacles).
Positions are absolute (world frame), unlike the observation's, because no robot is the
reference. Unused slots are zero with mask 0.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Protocol

import numpy as np
from numpy.typing import NDArray

from envs.geometry import CAPSULE_WIDTH
from envs.layout import NamedSlices


class WorldArrays(Protocol):
    """What :meth:`StateLayout.build_batch` reads of ``W`` worlds (an
    :class:`envs.physics.WorldBatch`), in world units."""

    robot_pose: NDArray[np.float64]  # (W, N, 3) x, y, theta
    robot_velocity: NDArray[np.float64]  # (W, N, 3) vx, vy, omega
    target_xy: NDArray[np.float64]  # (W, 2)
    target_velocity: NDArray[np.float64]  # (W, 2)
    capsules: NDArray[np.float64]  # (W, K, 5)
    capsule_velocity: NDArray[np.float64]  # (W, K, 2)
    time_s: NDArray[np.float64]  # (W,) since reset


@dataclass(frozen=True)
class StateLayout(NamedSlices):
    """Named slices of the flat state: ``max_team_size`` robots, ``max_obstacles`` capsules."""

    what = "state"

    def _field_shapes(self) -> dict[str, tuple[int, ...]]:
        r, k = self.max_team_size, self.max_obstacles
        return {
            "robot_mask": (r,),
            "robot_active": (r,),
            "robot_position": (r, 2),
            "robot_heading": (r, 2),
            "robot_velocity": (r, 3),
            "target_position": (2,),
            "target_velocity": (2,),
            "obstacle_mask": (k,),
            "obstacle_capsule": (k, CAPSULE_WIDTH),
            "obstacle_velocity": (k, 2),
            "time": (2,),
        }

    def build_batch(
        self, worlds: WorldArrays, active: NDArray[np.bool_], time_left_s: NDArray[np.floating]
    ) -> NDArray[np.float32]:
        """The flat states ``(W, size)`` of ``W`` worlds that share a team size and a capsule
        count, from their arrays in world units, with ``active`` ``(W, N)`` and the time left
        until truncation ``(W,)`` (s)."""
        robot_pose, capsules = worlds.robot_pose, worlds.capsules
        w, n, k = robot_pose.shape[0], robot_pose.shape[1], capsules.shape[1]
        if n > self.max_team_size or k > self.max_obstacles:
            raise ValueError(
                f"a world of {n} robots and {k} capsules does not fit a StateLayout of "
                f"max_team_size={self.max_team_size}, max_obstacles={self.max_obstacles}"
            )
        out = np.zeros((w, self.size), dtype=np.float32)
        v = self.unpack(out)
        v["robot_mask"][:, :n] = 1.0
        v["robot_active"][:, :n] = active
        v["robot_position"][:, :n] = robot_pose[:, :, 0:2]
        v["robot_heading"][:, :n, 0] = np.cos(robot_pose[:, :, 2])
        v["robot_heading"][:, :n, 1] = np.sin(robot_pose[:, :, 2])
        v["robot_velocity"][:, :n] = worlds.robot_velocity
        v["target_position"][:] = worlds.target_xy
        v["target_velocity"][:] = worlds.target_velocity
        v["obstacle_mask"][:, :k] = 1.0
        v["obstacle_capsule"][:, :k] = capsules
        v["obstacle_velocity"][:, :k] = worlds.capsule_velocity
        v["time"][:, 0] = worlds.time_s
        v["time"][:, 1] = time_left_s
        return out
