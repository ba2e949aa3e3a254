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

from collections.abc import Mapping
from dataclasses import dataclass, field
from itertools import zip_longest
from typing import Any, NamedTuple

import numpy as np
from numba import njit
from numpy.typing import NDArray

from envs.geometry import CAPSULE_WIDTH


@dataclass(frozen=True)
class NamedSlices:
    """Reading and writing a flat vector by field name: the base of the layout dataclasses.

    A subclass is a frozen dataclass that gives its field shapes by :meth:`_field_shapes`;
    ``what`` names the vector in error messages.
    """

    what = "vector"
    max_team_size: int
    max_obstacles: int
    shapes: dict[str, tuple[int, ...]] = field(init=False, repr=False)
    slices: dict[str, slice] = field(init=False, repr=False)
    size: int = field(init=False)

    def __post_init__(self) -> None:
        if self.max_team_size < 1 or self.max_obstacles < 1:
            raise ValueError(
                f"{type(self).__name__} needs max_team_size >= 1 and max_obstacles >= 1"
            )
        shapes = self._field_shapes()
        slices, start = {}, 0
        for name, shape in shapes.items():
            n = int(np.prod(shape))
            slices[name] = slice(start, start + n)
            start += n
        object.__setattr__(self, "shapes", shapes)
        object.__setattr__(self, "slices", slices)
        object.__setattr__(self, "size", start)

    def _field_shapes(self) -> dict[str, tuple[int, ...]]:
        """Every field's shape, in the vector's order."""
        raise NotImplementedError

    def unpack(self, flat: NDArray[np.floating]) -> dict[str, NDArray[np.floating]]:
        """Split ``(..., size)`` into named arrays ``(..., *shape)`` (views)."""
        array = np.asarray(flat)
        if array.ndim == 0 or array.shape[-1] != self.size:
            entries = array.shape[-1] if array.ndim else "no"
            raise ValueError(
                f"{self.what} has {entries} entries, this layout expects {self.size} "
                f"(max_team_size={self.max_team_size}, max_obstacles={self.max_obstacles})"
            )
        lead = array.shape[:-1]
        return {
            name: array[..., self.slices[name]].reshape(*lead, *shape)
            for name, shape in self.shapes.items()
        }

    def pack(self, fields: dict[str, NDArray[np.floating]], out: NDArray[np.float32]) -> None:
        """Write named arrays into ``out`` (``(size,)``); missing names are left as they are."""
        for name, value in fields.items():
            out[self.slices[name]] = np.asarray(value).reshape(-1)


@dataclass(frozen=True)
class ObservationLayout(NamedSlices):
    """Named slices of the flat observation for a team of at most ``max_team_size`` robots."""

    what = "observation"

    def _field_shapes(self) -> dict[str, tuple[int, ...]]:
        m, k = self.max_team_size - 1, self.max_obstacles
        return {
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

    @property
    def n_mates(self) -> int:
        return self.max_team_size - 1

    def describe(self) -> dict[str, Any]:
        """The layout as files record it (plain JSON values): its version, sizes and every
        field's name and shape, in order."""
        return {
            "version": LAYOUT_VERSION,
            "max_team_size": self.max_team_size,
            "max_obstacles": self.max_obstacles,
            "size": self.size,
            "fields": [[name, list(shape)] for name, shape in self.shapes.items()],
        }

    @classmethod
    def from_description(cls, recorded: Mapping[str, Any]) -> ObservationLayout:
        """The layout a file recorded with :meth:`describe`, checked against this library's.

        A description without ``version`` and ``fields`` (files written before they were
        recorded) is read as version 1, whose fields are this library's.

        Raises:
            ValueError: a missing or malformed size, another size, another layout version, or
                fields that differ from this library's layout (the first one named).
        """
        try:
            layout = cls(int(recorded["max_team_size"]), int(recorded["max_obstacles"]))
        except (KeyError, TypeError, ValueError) as error:
            raise ValueError(f"malformed observation layout entry {dict(recorded)!r}") from error
        if "size" in recorded and recorded["size"] != layout.size:
            raise ValueError(
                f"layout entry says size {recorded['size']} but max_team_size="
                f"{layout.max_team_size}, max_obstacles={layout.max_obstacles} give {layout.size}"
            )
        version = recorded.get("version", 1)
        if version != LAYOUT_VERSION:
            raise ValueError(
                f"observation layout version {version!r}; this library's is {LAYOUT_VERSION}"
            )
        fields = recorded.get("fields")
        if fields is None:
            return layout
        try:
            theirs = [(str(name), tuple(int(n) for n in shape)) for name, shape in fields]
        except (TypeError, ValueError) as error:
            raise ValueError(f"malformed observation layout fields {fields!r}") from error
        mine = [(name, tuple(shape)) for name, shape in layout.shapes.items()]
        for index, (recorded_field, own) in enumerate(zip_longest(theirs, mine)):
            if recorded_field != own:
                raise ValueError(
                    f"observation field {index} was recorded as {_field_text(recorded_field)}, "
                    f"this library's layout has {_field_text(own)} there"
                )
        return layout


def _field_text(entry: tuple[str, tuple[int, ...]] | None) -> str:
    return "nothing" if entry is None else f"{entry[0]!r} of shape {entry[1]}"


LAYOUT_VERSION = 1
"""Version of the observation layout's fields. Bump it when a field changes meaning; files
record it (:meth:`ObservationLayout.describe`) and are refused under another one."""


FIELD_ORDER: tuple[str, ...] = (
    "self_position",
    "self_heading",
    "self_velocity",
    "last_action",
    "mate_mask",
    "mate_position",
    "mate_velocity",
    "mate_heading",
    "mate_age",
    "target_known",
    "target_position",
    "target_velocity",
    "target_covariance",
    "target_visible",
    "target_unseen_time",
    "obstacle_mask",
    "obstacle_capsule",
    "obstacle_velocity",
)
"""The fields in the order :func:`fill_observations` writes them (the layout's own order)."""


def field_offsets(layout: ObservationLayout) -> NDArray[np.int64]:
    """Start index of every field of :data:`FIELD_ORDER` in the flat observation."""
    if tuple(layout.slices) != FIELD_ORDER:
        raise ValueError("ObservationLayout fields and FIELD_ORDER disagree")
    return np.array([layout.slices[name].start for name in FIELD_ORDER], dtype=np.int64)


class ObservationSources(NamedTuple):
    """What :func:`fill_observations` reads, in the order its callers pass it: ``N`` robots,
    ``K`` capsules (every capsule of the world), ``[reader, writer]`` for the RTDB's copies."""

    pose: NDArray[np.float64]  # (N, 3) x, y, theta
    velocity: NDArray[np.float64]  # (N, 3) vx, vy, omega
    last_action: NDArray[np.float64]  # (N, 3)
    mate_index: NDArray[np.intp]  # (N, M) writer of each mate slot
    mate_pose: NDArray[np.float64]  # (N, N, 3) the RTDB's copies of the poses
    mate_velocity: NDArray[np.float64]  # (N, N, 3)
    mate_time_s: NDArray[np.float64]  # (N, N) when each copy was published
    time_s: float
    target_known: NDArray[np.bool_]  # (N,) the CTE's
    target_state: NDArray[np.float64]  # (N, 4)
    target_covariance: NDArray[np.float64]  # (N, 4, 4)
    target_visible: NDArray[np.bool_]  # (N,) this robot's camera, now
    unseen_time_s: NDArray[np.float64]  # (N,)
    max_unseen_time_s: float
    capsules: NDArray[np.float64]  # (K, 5)
    capsule_velocity: NDArray[np.float64]  # (K, 2)
    clearance: NDArray[np.float64]  # (N, K) from each robot to each capsule


# The sources come as separate arguments and the tuple is rebuilt inside: numba types a
# NamedTuple argument field by field in Python on every call, arrays in C.
@njit(cache=True)
def fill_observations(
    out: NDArray[np.float32], offsets: NDArray[np.int64], *sources: Any
) -> None:  # pragma: no cover - compiled
    """Write every robot's observation into ``out`` (``(N, size)``, zeroed by the caller).

    ``offsets`` is :func:`field_offsets`; ``sources`` are the fields of
    :class:`ObservationSources`, in its order, as the module docstring's table reads them. Of
    the capsules the nearest ``K`` of the layout are kept, nearest first.
    """
    s = ObservationSources(*sources)
    # The mask fields' sizes are the slot counts.
    n_mate_slots = offsets[5] - offsets[4]
    max_obstacles = offsets[16] - offsets[15]
    n = s.pose.shape[0]
    n_mates = s.mate_index.shape[1]
    k_keep = min(max_obstacles, s.capsules.shape[0])
    for i in range(n):
        row = out[i]
        x, y = s.pose[i, 0], s.pose[i, 1]
        o = offsets[0]
        row[o], row[o + 1] = x, y
        o = offsets[1]
        row[o], row[o + 1] = np.cos(s.pose[i, 2]), np.sin(s.pose[i, 2])
        o = offsets[2]
        for c in range(3):
            row[o + c] = s.velocity[i, c]
            row[offsets[3] + c] = s.last_action[i, c]
        for slot in range(min(n_mates, n_mate_slots)):
            j = s.mate_index[i, slot]
            row[offsets[4] + slot] = 1.0
            row[offsets[5] + 2 * slot] = s.mate_pose[i, j, 0] - x
            row[offsets[5] + 2 * slot + 1] = s.mate_pose[i, j, 1] - y
            row[offsets[6] + 2 * slot] = s.mate_velocity[i, j, 0]
            row[offsets[6] + 2 * slot + 1] = s.mate_velocity[i, j, 1]
            row[offsets[7] + 2 * slot] = np.cos(s.mate_pose[i, j, 2])
            row[offsets[7] + 2 * slot + 1] = np.sin(s.mate_pose[i, j, 2])
            row[offsets[8] + slot] = s.time_s - s.mate_time_s[i, j]
        if s.target_known[i]:
            row[offsets[9]] = 1.0
            row[offsets[10]] = s.target_state[i, 0] - x
            row[offsets[10] + 1] = s.target_state[i, 1] - y
            row[offsets[11]] = s.target_state[i, 2]
            row[offsets[11] + 1] = s.target_state[i, 3]
            row[offsets[12]] = s.target_covariance[i, 0, 0]
            row[offsets[12] + 1] = s.target_covariance[i, 0, 1]
            row[offsets[12] + 2] = s.target_covariance[i, 1, 1]
        row[offsets[13]] = 1.0 if s.target_visible[i] else 0.0
        row[offsets[14]] = min(s.unseen_time_s[i], s.max_unseen_time_s)
        nearest = np.argsort(s.clearance[i], kind="mergesort")
        for slot in range(k_keep):
            k = nearest[slot]
            row[offsets[15] + slot] = 1.0
            base = offsets[16] + 5 * slot
            row[base] = s.capsules[k, 0] - x
            row[base + 1] = s.capsules[k, 1] - y
            row[base + 2] = s.capsules[k, 2] - x
            row[base + 3] = s.capsules[k, 3] - y
            row[base + 4] = s.capsules[k, 4]
            row[offsets[17] + 2 * slot] = s.capsule_velocity[k, 0]
            row[offsets[17] + 2 * slot + 1] = s.capsule_velocity[k, 1]
