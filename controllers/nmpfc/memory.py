"""Each robot's memory of the static capsules it has observed: a map for its planner.

A robot observes only the ``K`` capsules nearest to it (``EnvConfig.max_obstacles_observed``).
In a map of more capsules, a wall leaves the observation as the robot moves, and the planner
(:mod:`controllers.planning`), which plans on what the robot knows, then sees a way where the
wall is. The memory keeps the static capsules the robot has observed, in the world frame, and
gives the planner those it does not observe now, so that its map holds every wall it has seen.
Decentralised, as the rest of the NMPFC: a robot remembers only its own observations.

Each control step (:meth:`ObstacleMemory.update`), per robot:

- The observed capsules are moved to the world frame by the robot's own position in its
  observation (``self_position``; the observation's capsules are relative to it, in world
  axes, so the heading plays no part).
- A capsule is *static* when its observed velocity is exactly zero (the env's mark of a
  static one); moving ones are never remembered.
- Two capsules are *the same* when their radii agree within :data:`RADIUS_TOLERANCE_M` and
  their ends lie within :data:`MATCH_TOLERANCE_M` of one another (either way round). A static
  capsule the memory does not hold joins it; one it holds is marked as seen now.
- *Gone*: the observation holds the nearest ``K`` capsules, so a remembered capsule nearer than
  the farthest observed one (or any, when fewer than ``K`` slots are in use) that no observed
  capsule matches is not there any more (a moving obstacle that stood still at the first step,
  when the env reports every velocity as zero), and is forgotten.
- *Full*: a new capsule takes the place of the remembered one seen longest ago (the lowest slot
  among equals).

What the planner gets is the remembered capsules that no observed capsule matches, relative to
the robot, appended after the observed ones; the cost's obstacle term keeps the observed
capsules alone. When every capsule of a map is always observed nothing is appended, and the
controller runs exactly as without a memory.
"""

from __future__ import annotations

import copy
from typing import NamedTuple

import numpy as np
from numpy.typing import NDArray

from envs.geometry import CAPSULE_WIDTH, capsule_clearance
from envs.validation import require_integers

MATCH_TOLERANCE_M = 0.02
"""Ends of one capsule seen twice lie this close (m). A static capsule is reported exactly,
up to the float32 rounding of its coordinates relative to the robot (micrometres), so this only
has to be far below the gap between two distinct capsules."""
RADIUS_TOLERANCE_M = 1e-6
"""Radii of one capsule seen twice agree this closely (m): they are the same float32 number."""


class PlannerCapsules(NamedTuple):
    """Capsules for the planner's map besides the observed ones, relative to each robot."""

    capsules: NDArray[np.float64]
    """``(B, R, 5)`` ``ax, ay, bx, by`` relative to the robot (m, world axes), radius (m)."""
    mask: NDArray[np.bool_]
    """``(B, R)`` which slots are real."""


class ObstacleMemory:
    """The static capsules ``B`` robots have observed, up to ``capacity`` each, world frame.

    Args:
        capacity: capsules each robot keeps (>= 1).
        size: robots (rows) served.
    """

    def __init__(self, capacity: int, size: int) -> None:
        self.capacity = capacity
        require_integers(self, ("capacity",), 1)
        self.capsules = np.zeros((size, capacity, CAPSULE_WIDTH))
        """``(B, C, 5)`` remembered capsules in the world frame (m)."""
        self.mask = np.zeros((size, capacity), dtype=bool)
        """``(B, C)`` which slots hold a capsule."""
        self.last_seen = np.zeros((size, capacity), dtype=np.int64)
        """``(B, C)`` the update that last observed each slot's capsule (a count per row)."""
        self.updates = np.zeros(size, dtype=np.int64)
        """``(B,)`` updates each row has had since it was last forgotten."""

    @property
    def size(self) -> int:
        return int(self.mask.shape[0])

    def copy(self, rows: NDArray[np.intp] | slice | None = None) -> ObstacleMemory:
        """A copy holding the given rows (all of them by default)."""
        rows = slice(None) if rows is None else rows
        out = copy.copy(self)
        out.capsules = self.capsules[rows].copy()
        out.mask = self.mask[rows].copy()
        out.last_seen = self.last_seen[rows].copy()
        out.updates = self.updates[rows].copy()
        return out

    def put(self, rows: NDArray[np.intp], part: ObstacleMemory) -> None:
        """Write ``part`` (one row per entry of ``rows``) into the given rows, in place."""
        self.capsules[rows] = part.capsules
        self.mask[rows] = part.mask
        self.last_seen[rows] = part.last_seen
        self.updates[rows] = part.updates

    def forget(self, rows: NDArray[np.bool_]) -> None:
        """Empty the given rows (a new episode)."""
        self.mask[rows] = False
        self.capsules[rows] = 0.0
        self.last_seen[rows] = 0
        self.updates[rows] = 0

    def update(
        self,
        self_xy: NDArray[np.floating],
        capsules: NDArray[np.floating],
        velocity: NDArray[np.floating],
        mask: NDArray[np.bool_],
        valid: NDArray[np.bool_] | None = None,
    ) -> PlannerCapsules | None:
        """Merge one observation per row and return the capsules the planner should add.

        Args:
            self_xy: ``(B, 2)`` each robot's world position, from its observation (m).
            capsules: ``(B, K, 5)`` the observed capsules relative to the robot (m), all ``K``
                slots of the layout (the gone test reads whether every slot is in use).
            velocity: ``(B, K, 2)`` their velocities (m/s; exactly zero marks a static one).
            mask: ``(B, K)`` which slots are real.
            valid: ``(B,)`` rows to update (the others are left as they are and get nothing);
                ``None``: every row.

        Returns:
            The remembered capsules no observed capsule matches, relative to each robot, or
            ``None`` when no row has any.
        """
        here = np.asarray(self_xy, dtype=np.float64)
        observed = np.asarray(capsules, dtype=np.float64)
        moving = np.any(np.asarray(velocity) != 0.0, axis=-1)
        real = np.asarray(mask, dtype=bool)
        rows = range(self.size) if valid is None else np.flatnonzero(valid).tolist()
        slots = observed.shape[1]
        offset = np.concatenate([here, here, np.zeros((here.shape[0], 1))], axis=1)
        extra = np.zeros((self.size, self.capacity), dtype=bool)
        for b in rows:
            self.updates[b] += 1
            world = observed[b][real[b]] + offset[b]
            static = ~moving[b][real[b]]
            matched = self._matches(b, world)
            seen = np.any(matched & static[:, None], axis=0)
            self.last_seen[b, seen] = self.updates[b]
            for capsule in world[static & ~np.any(matched, axis=1)]:
                self._insert(b, capsule)
            unmatched = self.mask[b] & ~np.any(self._matches(b, world), axis=0)
            if unmatched.any():
                clearance = capsule_clearance(here[b], self.capsules[b])
                horizon = np.inf
                if real[b].sum() == slots:
                    horizon = capsule_clearance(here[b], world).max() - MATCH_TOLERANCE_M
                gone = unmatched & (clearance < horizon)
                self.mask[b, gone] = False
                extra[b] = unmatched & ~gone
        count = int(extra.sum(axis=1).max(initial=0))
        if count == 0:
            return None
        order = np.argsort(~extra, axis=1, kind="stable")[:, :count]
        picked = np.take_along_axis(extra, order, axis=1)
        relative = np.take_along_axis(self.capsules, order[..., None], axis=1) - offset[:, None]
        return PlannerCapsules(np.where(picked[..., None], relative, 0.0), picked)

    def _matches(self, row: int, world: NDArray[np.float64]) -> NDArray[np.bool_]:
        """``(n, C)`` which of the capsules ``world`` ``(n, 5)`` match which slots of ``row``."""
        held = self.capsules[row]
        a, b = world[:, None, 0:2], world[:, None, 2:4]
        ha, hb = held[None, :, 0:2], held[None, :, 2:4]

        def near(p: NDArray[np.float64], q: NDArray[np.float64]) -> NDArray[np.bool_]:
            gap: NDArray[np.bool_] = np.hypot(*np.moveaxis(p - q, -1, 0)) <= MATCH_TOLERANCE_M
            return gap

        ends = (near(a, ha) & near(b, hb)) | (near(a, hb) & near(b, ha))
        radius = np.abs(world[:, None, 4] - held[None, :, 4]) <= RADIUS_TOLERANCE_M
        same: NDArray[np.bool_] = ends & radius & self.mask[row][None, :]
        return same

    def _insert(self, row: int, capsule: NDArray[np.float64]) -> None:
        """Remember ``capsule`` (world frame) in ``row``: a free slot, else the one seen
        longest ago."""
        if self._matches(row, capsule[None]).any():
            return
        free = np.flatnonzero(~self.mask[row])
        slot = int(free[0]) if free.size else int(np.argmin(self.last_seen[row]))
        self.capsules[row, slot] = capsule
        self.mask[row, slot] = True
        self.last_seen[row, slot] = self.updates[row]
