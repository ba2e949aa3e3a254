"""Obstacle-aware distance to the ring: a grid distance field over one robot's map.

The NMPFC's distance term and the APF's attraction pull straight at the target, so a wall
between the robot and the target, a U round the target or a door in a wall is a local minimum
that no short horizon escapes (the paper's open problem: "singularities, where algorithms of path
planner can be used in order to exit entrapment situations"). This module replaces the straight
distance by the length of the shortest collision-free path through the obstacles the robot knows
(the capsules of its own observation: each robot plans on what it knows).

What is computed, per robot and control step, in the observation's frame (positions relative to
the robot, world axes):

- A grid of spacing ``resolution_m`` over the box round the robot, the target and the known
  capsules, clipped to ``max_extent_m``.
- Each node's clearance from a disc of the robot's radius to the capsules. Nodes with clearance
  below ``1.12 * resolution_m`` are *blocked*: a move of the search is at most ``sqrt(5)`` cells
  long, so a segment between two free nodes keeps a clearance of at least 0, and a path along
  the grid never brings the robot's centre closer than its radius to a capsule. Nodes clear by
  less than ``margin_m`` cost ``penalty`` times more, so paths keep the margin where there is
  room and still use a door where there is not.
- The *goal*: nodes that see the target (the segment to it crosses no capsule) take the value of
  the straight distance term ``|D_val - d|``: from there the robot reaches the ring along the
  line of sight. The ring is where the robot must be, and a ring point behind a wall is no
  use to a camera.
- A 16-connected Dijkstra from the goal outwards, so ``T(x)`` is the length of the shortest path
  from ``x`` to the ring with the final straight leg. Its moves overestimate a straight line by
  at most 2.7% (8-connected: 8.2%). First-order fast marching was tried first: near an
  obstacle's end, where the front starts as from a point, it overestimated by 5 cells at
  0.1 m against a fine-grid reference, so the simpler search is also the more accurate here.
  The search stops once every node within the robot's reach is settled, and takes nodes in
  the order of their value plus their straight distance to that box (A*), so the goal's far
  side is not explored.
- Blocked nodes are filled afterwards from the free ones (never the other way), so a robot that
  drifts close to a wall still reads a finite value that leads it out; nodes inside a capsule
  stay unknown.

The field is only needed where something can hide the target from the robot's reach: when no
known capsule comes within ``trigger_distance_m`` of the segment from the robot to the target, the
straight distance is exact and no field is built (status ``straight``). Where every corner of a
grid cell sees the target, :func:`field_value` returns the straight term itself, so a robot in the
open is steered exactly as the paper's cost steers it; in a cell partly in sight the corners in
sight hold the straight term at the point too (since 2026-12-25; their node's value before,
which made the term jump at the cell's edge and cut the ring's V to the nodes: a robot resting
there hopped from node to node with the target estimate's noise).

One call of :func:`build_fields` is one compiled call: the test of which rows need a field,
the map with the parked mates, every pass with its retry on the largest grid and the fallback
to the walls alone, with no Python between them. The search's work arrays are allocated once
per thread and grid side and reused; their contents on entry never matter, and nothing
returned is a view of them.

Statuses (:data:`PLAN_STATUSES`): ``straight`` (no field needed), ``ok``, ``unreachable`` (the
robot's node is not connected to the goal in its map) and ``no_goal`` (no free node sees the
target). The last two fall back to the straight distance, and a caller can tell them apart.
"""

from __future__ import annotations

import math
import threading
from dataclasses import dataclass
from typing import Any

import numpy as np
from numba import njit
from numpy.typing import NDArray

from envs.geometry import point_capsule_clearance

STATUS_STRAIGHT = 0
STATUS_OK = 1
STATUS_UNREACHABLE = 2
STATUS_NO_GOAL = 3
PLAN_STATUSES: tuple[str, ...] = ("straight", "ok", "unreachable", "no_goal")
PARKED_MATE_SPEED_MPS = 0.3
"""Below this speed a mate counts as parked (m/s): the planner maps it as a disc that blocks
the way (``PlannerConfig.mate_speed_mps``) and the NMPFC predicts it to hold still
(``NMPFCConfig.mate_speed_gate_mps``)."""
"""Names of the plan statuses, indexed by their code."""

_BOX_ROUNDS = 3
"""Rounds of growing a grid's box by the capsules near it."""
_FREE_CLEARANCE_CELLS = 1.12
"""Nodes are free from this clearance, in cells: more than half the longest move (sqrt(5) / 2),
so a move between two free nodes never brings the robot into contact."""
_SIGHT_BINS = 720
"""Angle bins of the line-of-sight test round the target."""
_PAD = 2
"""Border of the search's grids, in nodes: the longest move's reach along an axis."""
_NO_BIN = -2
"""Sight bin of a node that needs no sight test (inside a capsule)."""
_UNDECIDED = -1
"""Sight bin of a node too close to a bin's edge for :func:`_fast_atan2` to tell."""
_FAR = 0
_TRIAL = 1
_KNOWN = 2
_PENDING = 3


@dataclass(frozen=True, kw_only=True)
class PlannerConfig:
    """Grid and costs of the distance field."""

    resolution_m: float = 0.1
    """Grid spacing (m)."""
    margin_m: float = 0.15
    """Clearance from the robot's surface below which a node costs ``penalty`` times more (m)."""
    penalty: float = 3.0
    """Cost factor of nodes within ``margin_m`` of a capsule (>= 1)."""
    box_margin_m: float = 1.0
    """Free space added round the robot, the target and the capsules near them when sizing the
    grid, room for a path round an obstacle's end (m)."""
    max_extent_m: float = 10.0
    """Largest side of the grid's box (m); the box is clipped round the robot and the target."""
    trigger_distance_m: float = 0.1
    """A field is built when a known capsule comes this close to the segment from the robot to
    the target, plus the robot's reach over the horizon (m): only then can a predicted position
    lose sight of the target."""
    way_clearance_m: float | None = None
    """``None``: a node is a goal where the camera sees the target. A number: a node beyond
    the ring is a goal only if the robot's disc, swept along its straight way to the ring, keeps
    this clearance from every capsule (m); where a jamb or a wall's end grazes that way, the
    field leads on to where it is clear (a door's axis). With the cost's obstacle protection
    radius (``CostParams.obstacle_protection_m``, 0.2 m) no goal's straight way enters a
    protection zone, where the attraction is cut; but the D term then differs from the paper's
    next to a wall's end the ball is in sight past (the README's navigation section)."""
    mate_speed_mps: float = PARKED_MATE_SPEED_MPS
    """Observed mates slower than this join the map of a field that walls make necessary, as
    discs of the robot's radius that block the way (m/s; 0 leaves mates out, ``inf`` takes
    every observed mate): a mate parked in a door closes it. The goal stays the walls' (where
    the target is in sight past the walls), so the term is the paper's wherever it was. A
    faster mate is on its way out and is left to the cost's mate term."""
    field_boundary: bool = False
    """Put the field's four boundary walls in the map besides the capsules the robot observes
    (the field's size is the plant's, which every robot knows; the NMPFC's predictor adds them).
    A robot observes only its nearest capsules, so in a map of many walls the boundary beyond a
    wall's end often drops out of its map and the field leads the robot round that end, outside
    the field. The cost's obstacle term keeps the observed capsules alone."""

    def __post_init__(self) -> None:
        for name in ("resolution_m", "box_margin_m", "max_extent_m"):
            value = getattr(self, name)
            if not isinstance(value, int | float) or not math.isfinite(value) or value <= 0:
                raise ValueError(f"PlannerConfig.{name} must be a positive number, got {value!r}")
        for name in ("margin_m", "trigger_distance_m"):
            value = getattr(self, name)
            if not isinstance(value, int | float) or not math.isfinite(value) or value < 0:
                raise ValueError(
                    f"PlannerConfig.{name} must be a non-negative number, got {value!r}"
                )
        way = self.way_clearance_m
        if way is not None and (
            not isinstance(way, int | float) or not math.isfinite(way) or way < 0
        ):
            raise ValueError(
                f"PlannerConfig.way_clearance_m must be None or a non-negative number, got {way!r}"
            )
        speed = self.mate_speed_mps
        if not isinstance(speed, int | float) or math.isnan(speed) or speed < 0:
            raise ValueError(
                f"PlannerConfig.mate_speed_mps must be a non-negative number or inf, got {speed!r}"
            )
        if not isinstance(self.field_boundary, bool):
            raise ValueError(
                f"PlannerConfig.field_boundary must be a bool, got {self.field_boundary!r}"
            )
        if not isinstance(self.penalty, int | float) or not 1.0 <= self.penalty < math.inf:
            raise ValueError(f"PlannerConfig.penalty must be a number >= 1, got {self.penalty!r}")
        if self.max_extent_m < 4 * self.resolution_m:
            raise ValueError(
                "PlannerConfig.max_extent_m must be at least 4 * resolution_m, got "
                f"{self.max_extent_m!r} with resolution_m {self.resolution_m!r}"
            )

    @property
    def max_nodes_per_side(self) -> int:
        """Nodes along the longest side of a grid."""
        return int(math.ceil(self.max_extent_m / self.resolution_m)) + 1


@dataclass(frozen=True)
class DistanceFields:
    """The distance fields of ``B`` robots, each in its own robot's frame.

    Node ``(iy, ix)`` of row ``b`` sits at ``origin[b] + resolution_m * (ix, iy)``.
    """

    values: NDArray[np.float64]
    """``(B, NY, NX)`` path length to the ring (m; inf where unknown)."""
    sees_target: NDArray[np.bool_]
    """``(B, NY, NX)`` nodes in sight of the target; the free ones are the goal."""
    free: NDArray[np.bool_]
    """``(B, NY, NX)`` nodes a path may use (clear of every capsule by ``1.12 h``)."""
    origin: NDArray[np.float64]
    """``(B, 2)`` position of node ``(0, 0)`` (m)."""
    shape: NDArray[np.int64]
    """``(B, 2)`` nodes used along x and y."""
    status: NDArray[np.int64]
    """``(B,)`` plan status code, see :data:`PLAN_STATUSES`."""
    resolution_m: float
    """Grid spacing (m)."""
    target_xy: NDArray[np.float64]
    """``(B, 2)`` the target the field leads to (m)."""
    desired_distance_m: float
    """D_val (m)."""

    @property
    def size(self) -> int:
        return int(self.status.shape[0])

    def status_names(self) -> tuple[str, ...]:
        """Per-row status, as words."""
        return tuple(PLAN_STATUSES[int(code)] for code in self.status)

    def rows(self, index: NDArray[np.intp]) -> DistanceFields:
        """The fields of the given robots only."""
        return DistanceFields(
            self.values[index],
            self.sees_target[index],
            self.free[index],
            self.origin[index],
            self.shape[index],
            self.status[index],
            self.resolution_m,
            self.target_xy[index],
            self.desired_distance_m,
        )

    def value(self, points: NDArray[np.float64]) -> NDArray[np.float64]:
        """Path length ``(B, ...)`` to the ring from points ``(B, ..., 2)`` (robot frame, m)."""
        points = np.asarray(points, dtype=np.float64)
        flat = np.ascontiguousarray(points.reshape(self.size, -1, 2))
        out = np.empty(flat.shape[:2])
        _values_kernel(
            flat,
            self.values,
            self.sees_target,
            self.origin,
            self.shape,
            self.status,
            self.resolution_m,
            self.target_xy,
            self.desired_distance_m,
            out,
        )
        return out.reshape(points.shape[:-1])

    def gradient(self, points: NDArray[np.float64], step_m: float = 1e-3) -> NDArray[np.float64]:
        """Central-difference gradient ``(B, ..., 2)`` of :meth:`value` at ``points``."""
        points = np.asarray(points, dtype=np.float64)
        dx = np.array([step_m, 0.0])
        dy = np.array([0.0, step_m])
        gx = self.value(points + dx) - self.value(points - dx)
        gy = self.value(points + dy) - self.value(points - dy)
        return np.stack([gx, gy], axis=-1) / (2.0 * step_m)

    def path(self, start: NDArray[np.float64], row: int = 0) -> NDArray[np.float64]:
        """The grid path ``(P, 2)`` from ``start`` (robot frame) to the goal, by steepest descent
        over the search's moves; empty when the start's node is blocked or unknown."""
        h = self.resolution_m
        nx, ny = int(self.shape[row, 0]), int(self.shape[row, 1])
        values = self.values[row]
        ix = int(round((start[0] - self.origin[row, 0]) / h))
        iy = int(round((start[1] - self.origin[row, 1]) / h))
        free = self.free[row]
        if not (0 <= ix < nx and 0 <= iy < ny) or not (
            free[iy, ix] and math.isfinite(values[iy, ix])
        ):
            return np.zeros((0, 2))
        points = [(ix, iy)]
        while not self.sees_target[row, iy, ix]:
            best, best_value = (ix, iy), values[iy, ix]
            for ox, oy in _MOVES:
                jx, jy = ix + int(ox), iy + int(oy)
                if 0 <= jx < nx and 0 <= jy < ny and free[jy, jx] and values[jy, jx] < best_value:
                    best, best_value = (jx, jy), values[jy, jx]
            if best == (ix, iy):
                break
            ix, iy = best
            points.append(best)
        grid = np.asarray(points, dtype=np.float64)
        return self.origin[row] + h * grid


def build_fields(
    config: PlannerConfig,
    target_xy: NDArray[np.float64],
    capsules: NDArray[np.float64],
    capsule_mask: NDArray[np.bool_],
    *,
    robot_radius_m: float,
    desired_distance_m: float,
    reach_m: NDArray[np.float64] | None = None,
    force: bool = False,
    mates_xy: NDArray[np.float64] | None = None,
    mates_velocity: NDArray[np.float64] | None = None,
    mate_mask: NDArray[np.bool_] | None = None,
) -> DistanceFields:
    """Distance fields of ``B`` robots from what each knows.

    Args:
        config: grid and costs.
        target_xy: ``(B, 2)`` target relative to each robot (m).
        capsules: ``(B, K, 5)`` obstacle capsules relative to each robot (m).
        capsule_mask: ``(B, K)`` which capsule slots are real.
        robot_radius_m: the robot's radius (m).
        desired_distance_m: D_val, the ring's radius (m).
        reach_m: ``(B,)`` how far each robot can move over the horizon (m). The field is
            built where a capsule comes within ``reach + trigger_distance_m`` of the segment
            from the robot to the target, and only as far as the robot's reach. ``None``
            builds every needed field whole (for paths and tests), with a reach of 0.
            ``-inf`` marks a row that needs no field (a robot with no target to reach): it
            is never built, and ``force`` refuses it.
        force: build every row's field even where the straight distance is exact.
        mates_xy: ``(B, M, 2)`` observed mates relative to each robot (m), or ``None``.
        mates_velocity: ``(B, M, 2)`` their velocities (m/s); mates slower than
            ``config.mate_speed_mps`` join the map (walls alone decide whether a field is
            needed). Where the mates close every way, the field is the walls' alone.
        mate_mask: ``(B, M)`` which mate slots are real.
    """
    target_xy = np.ascontiguousarray(target_xy, dtype=np.float64)
    capsules = np.ascontiguousarray(capsules, dtype=np.float64)
    mask = np.ascontiguousarray(capsule_mask, dtype=np.bool_)
    n = target_xy.shape[0]
    reach = np.zeros(n) if reach_m is None else np.asarray(reach_m, dtype=np.float64)
    # A Python loop: the arrays are short, and numpy's reductions cost more than the check.
    if reach.shape != (n,) or not all(
        0.0 <= r < math.inf or (r == -math.inf and not force) for r in reach.tolist()
    ):
        raise ValueError(
            f"build_fields: reach_m must be None or ({n},) finite non-negative distances (m), "
            f"or -inf for a row that needs no field (not with force=True), got {reach_m!r}"
        )
    trigger = reach + config.trigger_distance_m
    watch = np.full(n, np.inf) if reach_m is None else reach + config.resolution_m
    if mates_xy is None or config.mate_speed_mps <= 0.0:
        mates_xy = mates_velocity = np.zeros((n, 0, 2))
        mate_mask = np.zeros((n, 0), dtype=np.bool_)
    elif mates_velocity is None or mate_mask is None:
        raise ValueError("build_fields: mates_xy needs mates_velocity and mate_mask")
    side = config.max_nodes_per_side
    values, sees, free, origin, shape, status = _plan_kernel(
        target_xy,
        capsules,
        mask,
        np.ascontiguousarray(mates_xy, dtype=np.float64),
        np.ascontiguousarray(mates_velocity, dtype=np.float64),
        np.ascontiguousarray(mate_mask, dtype=np.bool_),
        float(config.mate_speed_mps),
        force,
        trigger,
        watch,
        robot_radius_m,
        desired_distance_m,
        float(config.resolution_m),
        float(config.margin_m),
        float(config.penalty),
        float(config.box_margin_m),
        float(config.max_extent_m),
        -1.0 if config.way_clearance_m is None else robot_radius_m + config.way_clearance_m,
        _BIN_COS,
        _BIN_SIN,
        # Each row's field until the last pass: the output's size is known only then.
        np.empty((n, side, side)),
        np.empty((n, side, side), dtype=np.bool_),
        np.empty((n, side, side), dtype=np.bool_),
        *_workspace(side).arrays,
    )
    return DistanceFields(
        values,
        sees,
        free,
        origin,
        shape,
        status,
        config.resolution_m,
        target_xy,
        desired_distance_m,
    )


class _Workspace:
    """The search's work arrays for grids of up to ``side`` by ``side`` nodes, allocated once
    per thread and grid side and reused by every call (their contents on entry never matter):
    they are as large as the largest grid, and a small field's search touches a corner."""

    def __init__(self, side: int) -> None:
        self.side = side
        padded = (side + 2 * _PAD) ** 2
        nodes = side * side
        capacity = 16 * nodes
        self.arrays: tuple[NDArray[Any], ...] = (
            np.empty(nodes),  # clearance
            np.empty(padded),  # field
            np.empty(padded),  # cost
            np.empty(padded),  # to_box
            np.empty(padded),  # distance
            np.empty(capacity),  # heap keys
            np.empty(padded, dtype=np.int64),  # sight_bin
            np.empty(capacity, dtype=np.int64),  # heap items
            np.empty(padded, dtype=np.bool_),  # free
            np.empty(padded, dtype=np.bool_),  # fillable
            np.empty(padded, dtype=np.bool_),  # in_box
            np.empty(padded, dtype=np.int8),  # state
            np.empty(padded, dtype=np.uint8),  # opening
            np.empty(padded, dtype=np.uint8),  # edge
        )


_WORKSPACES = threading.local()
"""Each thread's :class:`_Workspace` per grid side (the kernels hold the GIL, but a thread
must not share another's arrays if they ever release it)."""


def _workspace(side: int) -> _Workspace:
    """This thread's workspace for grids of ``side`` nodes a side."""
    spaces: dict[int, _Workspace] | None = getattr(_WORKSPACES, "by_side", None)
    if spaces is None:
        spaces = _WORKSPACES.by_side = {}
    work = spaces.get(side)
    if work is None:
        work = spaces[side] = _Workspace(side)
    return work


@njit(cache=True, error_model="numpy")
def _plan_kernel(
    target_xy: NDArray[np.float64],
    capsules: NDArray[np.float64],
    mask: NDArray[np.bool_],
    mates_xy: NDArray[np.float64],
    mates_velocity: NDArray[np.float64],
    mate_mask: NDArray[np.bool_],
    mate_speed: float,
    force: bool,
    trigger: NDArray[np.float64],
    watch: NDArray[np.float64],
    robot_radius: float,
    desired: float,
    h: float,
    margin: float,
    penalty: float,
    box_margin: float,
    max_extent: float,
    way_radius: float,
    bin_cos: NDArray[np.float64],
    bin_sin: NDArray[np.float64],
    *work: NDArray[Any],
) -> tuple[
    NDArray[np.float64],
    NDArray[np.bool_],
    NDArray[np.bool_],
    NDArray[np.float64],
    NDArray[np.int64],
    NDArray[np.int64],
]:  # pragma: no cover - compiled
    """The whole of :func:`build_fields` after its checks, in one compiled call: which rows
    need a field, the map with the parked mates, the passes on each row's box and, where a
    row is unreachable there, on the largest grid; and the fallback to the walls alone where
    the mates close every way. ``work`` is :func:`_fields_kernel`'s arrays from ``values`` on:
    each row's field until the last pass, then the search's work arrays. Returns ``values, sees,
    free, origin, shape, status``, the arrays as large as the largest grid any pass used (beyond
    a row's own grid: unknown)."""
    n = target_xy.shape[0]
    origin = np.zeros((n, 2))
    shape = np.ones((n, 2), dtype=np.int64)
    status = np.zeros(n, dtype=np.int64)
    needed = np.ones(n, dtype=np.bool_)
    if not force:
        _needs_field_kernel(target_xy, capsules, mask, trigger, needed)
    dims = np.ones(2, dtype=np.int64)
    if needed.any():
        k_walls, k_mates = capsules.shape[1], mates_xy.shape[1]
        parked = np.zeros((n, k_mates), dtype=np.bool_)
        near = np.zeros(n, dtype=np.bool_)
        for b in range(n):
            for j in range(k_mates):
                speed = np.hypot(mates_velocity[b, j, 0], mates_velocity[b, j, 1])
                parked[b, j] = mate_mask[b, j] and speed < mate_speed
                near[b] = near[b] or parked[b, j]
        settings = (robot_radius, desired, h, margin, penalty, box_margin, max_extent, way_radius)
        plan = (target_xy, watch, settings, bin_cos, bin_sin, origin, shape, status, dims, work)
        if not near.any():
            _build_rows(capsules, mask, capsules, mask, needed, plan)
        else:
            map_capsules = np.empty((n, k_walls + k_mates, 5))
            map_mask = np.empty((n, k_walls + k_mates), dtype=np.bool_)
            map_capsules[:, :k_walls] = capsules
            map_mask[:, :k_walls] = mask
            for b in range(n):
                for j in range(k_mates):
                    x, y = mates_xy[b, j, 0], mates_xy[b, j, 1]
                    disc = map_capsules[b, k_walls + j]
                    disc[0], disc[1], disc[2], disc[3], disc[4] = x, y, x, y, robot_radius
                    map_mask[b, k_walls + j] = parked[b, j]
            _build_rows(capsules, mask, capsules, mask, needed & ~near, plan)
            rows = needed & near
            _build_rows(capsules, mask, map_capsules, map_mask, rows, plan)
            # The mates close every way (or hide the target from every free node): plan on
            # the walls alone, and leave the mates to the cost's mate term.
            closed = rows & ((status == STATUS_UNREACHABLE) | (status == STATUS_NO_GOAL))
            _build_rows(capsules, mask, capsules, mask, closed, plan)
    values = np.full((n, dims[0], dims[1]), np.inf)
    sees = np.zeros(values.shape, dtype=np.bool_)
    free_out = np.zeros(values.shape, dtype=np.bool_)
    row_values, row_sees, row_free = work[0], work[1], work[2]
    for b in range(n):
        if needed[b]:
            nx, ny = shape[b, 0], shape[b, 1]
            values[b, :ny, :nx] = row_values[b, :ny, :nx]
            sees[b, :ny, :nx] = row_sees[b, :ny, :nx]
            free_out[b, :ny, :nx] = row_free[b, :ny, :nx]
    return values, sees, free_out, origin, shape, status


@njit(cache=True, error_model="numpy")
def _build_rows(
    walls: NDArray[np.float64],
    wall_mask: NDArray[np.bool_],
    capsules: NDArray[np.float64],
    mask: NDArray[np.bool_],
    rows: NDArray[np.bool_],
    plan: Any,
) -> None:  # pragma: no cover - compiled
    """The given rows' fields on the grids the ``walls`` size, through the ``capsules`` (the
    walls first); a row unreachable there tries once more on the largest grid: the way may
    leave the box round robot and target (a door beyond it). ``plan`` is what every pass of
    :func:`_plan_kernel` shares (:func:`_grid_pass`)."""
    if not rows.any():
        return
    _grid_pass(walls, wall_mask, capsules, mask, rows, False, plan)
    status = plan[7]  # the rows' plan status, written by the pass
    retry = rows & (status == STATUS_UNREACHABLE)
    if retry.any():
        _grid_pass(walls, wall_mask, capsules, mask, retry, True, plan)


@njit(cache=True, error_model="numpy")
def _grid_pass(
    walls: NDArray[np.float64],
    wall_mask: NDArray[np.bool_],
    capsules: NDArray[np.float64],
    mask: NDArray[np.bool_],
    rows: NDArray[np.bool_],
    whole: bool,
    plan: Any,
) -> None:  # pragma: no cover - compiled
    """One pass over the given rows: their grids (``whole``: the largest), then their fields.
    ``plan`` is ``(target_xy, watch, settings, bin_cos, bin_sin, origin, shape, status, dims,
    work)``, as :func:`_plan_kernel` names them: ``settings`` its scalars from
    ``robot_radius`` to ``way_radius``, ``work`` :func:`_fields_kernel`'s arrays from
    ``values`` on. ``dims`` grows to the largest grid of the pass; the heap's capacity is that
    grid's, as when each pass had arrays of its own."""
    target_xy, watch, settings, bin_cos, bin_sin, origin, shape, status, dims, work = plan
    robot_radius, desired, h, margin, penalty, box_margin, max_extent, way_radius = settings
    _boxes_kernel(
        target_xy,
        walls,
        wall_mask,
        rows,
        robot_radius,
        h,
        margin,
        box_margin,
        max_extent,
        whole,
        origin,
        shape,
    )
    pass_ny, pass_nx = 1, 1
    for b in range(rows.shape[0]):
        if rows[b]:
            pass_nx, pass_ny = max(pass_nx, shape[b, 0]), max(pass_ny, shape[b, 1])
            work[1][b, : shape[b, 1], : shape[b, 0]] = False
    dims[0], dims[1] = max(dims[0], pass_ny), max(dims[1], pass_nx)
    _fields_kernel(
        target_xy,
        capsules,
        mask,
        rows,
        robot_radius,
        desired,
        h,
        margin,
        penalty,
        origin,
        shape,
        status,
        watch,
        way_radius,
        walls.shape[1],
        bin_cos,
        bin_sin,
        16 * pass_ny * pass_nx,
        *work,
    )


@njit(cache=True, error_model="numpy")
def _segment_capsule_gap(
    ax: float, ay: float, bx: float, by: float, capsule: NDArray[np.float64]
) -> float:  # pragma: no cover - compiled
    """Distance from segment a-b to a capsule's surface (negative inside; 0 on a crossing)."""
    cx, cy, dx, dy = capsule[0], capsule[1], capsule[2], capsule[3]
    ux, uy = bx - ax, by - ay
    vx, vy = dx - cx, dy - cy
    denominator = ux * vy - uy * vx
    if denominator != 0.0:
        s = ((cx - ax) * vy - (cy - ay) * vx) / denominator
        t = ((cx - ax) * uy - (cy - ay) * ux) / denominator
        if 0.0 <= s <= 1.0 and 0.0 <= t <= 1.0:
            return -capsule[4]
    gap = min(
        point_capsule_clearance(ax, ay, capsule, 0.0),
        point_capsule_clearance(bx, by, capsule, 0.0),
    )
    gap = min(gap, _point_segment_distance(cx, cy, ax, ay, bx, by) - capsule[4])
    return min(gap, _point_segment_distance(dx, dy, ax, ay, bx, by) - capsule[4])


@njit(cache=True, error_model="numpy")
def _point_segment_distance(
    px: float, py: float, ax: float, ay: float, bx: float, by: float
) -> float:  # pragma: no cover - compiled
    ux, uy = bx - ax, by - ay
    length_sq = ux * ux + uy * uy
    t = 0.0
    if length_sq > 0.0:
        t = min(1.0, max(0.0, ((px - ax) * ux + (py - ay) * uy) / length_sq))
    dx, dy = px - ax - t * ux, py - ay - t * uy
    return math.sqrt(dx * dx + dy * dy)


@njit(cache=True, error_model="numpy")
def _needs_field_kernel(
    target_xy: NDArray[np.float64],
    capsules: NDArray[np.float64],
    mask: NDArray[np.bool_],
    trigger_m: NDArray[np.float64],
    out: NDArray[np.bool_],
) -> None:  # pragma: no cover - compiled
    for b in range(target_xy.shape[0]):
        out[b] = False
        for k in range(capsules.shape[1]):
            if mask[b, k]:
                gap = _segment_capsule_gap(
                    0.0, 0.0, target_xy[b, 0], target_xy[b, 1], capsules[b, k]
                )
                if gap < trigger_m[b]:
                    out[b] = True
                    break


@njit(cache=True, error_model="numpy")
def _ray_capsule_hit(
    px: float, py: float, ux: float, uy: float, capsule: NDArray[np.float64]
) -> float:  # pragma: no cover - compiled
    """Distance along the unit ray ``p + t u`` (t >= 0) to a capsule, inf on a miss."""
    r = capsule[4]
    best = np.inf
    ax, ay, bx, by = capsule[0], capsule[1], capsule[2], capsule[3]
    # The two end discs.
    for cx, cy in ((ax, ay), (bx, by)):
        mx, my = px - cx, py - cy
        along = mx * ux + my * uy
        c = mx * mx + my * my - r * r
        disc = along * along - c
        if disc >= 0.0:
            root = math.sqrt(disc)
            t = 0.0 if c < 0.0 else -along - root
            if t >= 0.0 and t < best:
                best = t
    # The two flat sides, offset by r from the segment.
    sx, sy = bx - ax, by - ay
    length = math.sqrt(sx * sx + sy * sy)
    if length > 0.0:
        sx, sy = sx / length, sy / length
        nx, ny = -sy, sx
        for side in (-1.0, 1.0):
            qx, qy = ax + side * r * nx, ay + side * r * ny
            # Solve p + t u = q + s (b - a) / length for t, s.
            cross_u_s = ux * sy - uy * sx
            if cross_u_s != 0.0:
                wx, wy = qx - px, qy - py
                t = (wx * sy - wy * sx) / cross_u_s
                s = (wx * uy - wy * ux) / cross_u_s
                if t >= 0.0 and 0.0 <= s <= length and t < best:
                    best = t
    return best


@njit(cache=True, error_model="numpy", inline="always")
def _heap_push(
    keys: NDArray[np.float64], items: NDArray[np.int64], size: int, key: float, item: int
) -> int:  # pragma: no cover - compiled
    """Push onto the binary min-heap ``keys[:size]``; return the new size."""
    i = size
    while i > 0:
        parent = (i - 1) // 2
        if keys[parent] <= key:
            break
        keys[i], items[i] = keys[parent], items[parent]
        i = parent
    keys[i], items[i] = key, item
    return size + 1


@njit(cache=True, error_model="numpy", inline="always")
def _heap_pop(
    keys: NDArray[np.float64], items: NDArray[np.int64], size: int
) -> int:  # pragma: no cover - compiled
    """Move the smallest entry to index ``size - 1``; return the new size."""
    size -= 1
    top_key, top_item = keys[0], items[0]
    key, item = keys[size], items[size]
    i = 0
    while True:
        left = 2 * i + 1
        if left >= size:
            break
        smallest, smallest_key = i, key
        if keys[left] < smallest_key:
            smallest, smallest_key = left, keys[left]
        if left + 1 < size and keys[left + 1] < smallest_key:
            smallest = left + 1
        if smallest == i:
            break
        keys[i], items[i] = keys[smallest], items[smallest]
        i = smallest
    keys[i], items[i] = key, item
    keys[size], items[size] = top_key, top_item
    return size


# 16-connected moves (every step to a node within two cells whose offset is not a multiple of
# a shorter one): the path length along them overestimates a straight line by at most 2.7%
# (midway between two move directions 26.6 degrees apart), where 8-connected Dijkstra
# overestimates by up to 8.2%.
_MOVES = np.array(
    [
        (dx, dy)
        for dy in range(-2, 3)
        for dx in range(-2, 3)
        if (dx or dy) and math.gcd(abs(dx), abs(dy)) == 1
    ],
    dtype=np.int64,
)
SEARCH_MOVES = _MOVES
"""``(16, 2)`` the search's moves between grid nodes, in cells (x, y)."""
_MOVE_LENGTHS = np.hypot(_MOVES[:, 0], _MOVES[:, 1])
_STEPS = np.array([(1, 0), (-1, 0), (0, 1), (0, -1)], dtype=np.int64)
_STEP_LENGTHS = np.ones(4)


@njit(cache=True, error_model="numpy")
def _dijkstra(
    values: NDArray[np.float64],
    allowed: NDArray[np.bool_],
    offsets: NDArray[np.int64],
    steps: NDArray[np.float64],
    grid: Any,
) -> None:  # pragma: no cover - compiled
    """Dijkstra from the known nodes into the ``allowed`` ones, over a grid of ``nx`` by ``ny``
    nodes stored with a border of :data:`_PAD` nodes, which no move may enter (``allowed`` is
    false there). A move ``m`` goes from node ``p`` to ``p + offsets[m]`` and costs
    ``steps[m]`` (half its length) times the sum of the cost factors of its two ends. It stops
    once every allowed node of the box (``in_box``) is settled: nothing beyond the robot's
    reach is looked up.

    Nodes are taken in the order of their value plus their straight distance to the box
    (``to_box``, A* towards the box): that distance never exceeds the cost of a path to the
    box, so every node settled has its Dijkstra value, and the goal's far side, which cannot
    lead to the box any shorter, is left unexplored. A box over the whole grid is plain
    Dijkstra. The queue is a binary heap with lazy deletion in the first ``capacity`` slots of
    ``keys`` and ``items``; when they are full, stale entries are dropped.

    ``grid`` is what both searches of a field share: ``(state, cost, in_box, to_box, nx, ny,
    keys, items, capacity, opening, edge)``, ``state`` each node's search state and ``cost``
    its cost factor, ``opening`` and ``edge`` scratch space."""
    state, cost, in_box, to_box, nx, ny, keys, items, capacity, opening, edge = grid
    stride = nx + 2 * _PAD
    remaining = 0
    for iy in range(ny):
        row = (iy + _PAD) * stride + _PAD
        for p in range(row, row + nx):
            if in_box[p] and allowed[p] and state[p] != _KNOWN:
                remaining += 1
    # Only known nodes on the edge of the known region can improve anything: inside it, the
    # values are the straight term, which no path through it can beat. An edge node has a
    # move into an allowed node not yet known.
    for p in range((ny + 2 * _PAD) * stride):
        opening[p] = allowed[p] & (state[p] != _KNOWN)
    # Every node from the first row's first node to the last row's last one: its moves stay
    # in the padded grid.
    first, last = _PAD * stride + _PAD, (ny + _PAD) * stride - _PAD
    edge[first:last] = 0
    into = edge[first:last]
    for m in range(offsets.shape[0]):
        # Slices, not ``edge[p] |= opening[p + offset]``, which compiles to a scalar loop.
        moved = opening[first + offsets[m] : last + offsets[m]]
        for k in range(last - first):
            into[k] = into[k] | moved[k]
    size = 0
    for iy in range(ny):
        row = (iy + _PAD) * stride + _PAD
        for p in range(row, row + nx):
            if state[p] == _KNOWN and edge[p]:
                size = _heap_push(keys, items, size, values[p] + to_box[p], p)
    for e in range(size):
        p = items[e]
        state[p] = _TRIAL
        # Settled again when popped: count it, or the search stops short of the box.
        if allowed[p] and in_box[p]:
            remaining += 1
    while size > 0 and remaining > 0:
        size = _heap_pop(keys, items, size)
        key, p = keys[size], items[size]
        if state[p] == _KNOWN or key > values[p] + to_box[p]:
            continue
        value = values[p]
        if allowed[p] and in_box[p]:
            remaining -= 1
        state[p] = _KNOWN
        for m in range(offsets.shape[0]):
            q = p + offsets[m]
            if state[q] == _KNOWN or not allowed[q]:
                continue
            update = value + steps[m] * (cost[p] + cost[q])
            if update < values[q]:
                values[q] = update
                state[q] = _TRIAL
                if size == capacity:
                    # Lazy deletion leaves stale entries; drop them when the heap is full.
                    kept = 0
                    for e in range(size):
                        r = items[e]
                        if state[r] != _KNOWN and keys[e] <= values[r] + to_box[r]:
                            keys[kept], items[kept] = keys[e], items[e]
                            kept += 1
                    size = 0
                    for e in range(kept):
                        size = _heap_push(keys, items, size, keys[e], items[e])
                size = _heap_push(keys, items, size, update + to_box[q], q)


@njit(cache=True, error_model="numpy")
def _clip_segment(
    ax: float, ay: float, bx: float, by: float, lo_x: float, hi_x: float, lo_y: float, hi_y: float
) -> tuple[float, float]:  # pragma: no cover - compiled
    """Parameters ``(t0, t1)`` of the part of segment a-b inside the box (Liang-Barsky);
    ``t0 > t1`` when it misses the box."""
    t0, t1 = 0.0, 1.0
    dx, dy = bx - ax, by - ay
    for p, q in ((-dx, ax - lo_x), (dx, hi_x - ax), (-dy, ay - lo_y), (dy, hi_y - ay)):
        if p == 0.0:
            if q < 0.0:
                return 1.0, 0.0
        elif p < 0.0:
            t0 = max(t0, q / p)
        else:
            t1 = min(t1, q / p)
    return t0, t1


@njit(cache=True, error_model="numpy")
def _boxes_kernel(
    target_xy: NDArray[np.float64],
    capsules: NDArray[np.float64],
    mask: NDArray[np.bool_],
    needed: NDArray[np.bool_],
    robot_radius: float,
    h: float,
    margin: float,
    box_margin: float,
    max_extent: float,
    whole: bool,
    origin: NDArray[np.float64],
    shape: NDArray[np.int64],
) -> None:  # pragma: no cover - compiled
    """Each needed row's grid: the box round the robot, the target and the capsules near them,
    or with ``whole`` the largest box, centred between robot and target."""
    side = int(math.ceil(max_extent / h)) + 1
    for b in range(target_xy.shape[0]):
        if not needed[b]:
            continue
        tx, ty = target_xy[b, 0], target_xy[b, 1]
        lo_x, hi_x = min(0.0, tx) - box_margin, max(0.0, tx) + box_margin
        lo_y, hi_y = min(0.0, ty) - box_margin, max(0.0, ty) + box_margin
        reach = robot_radius + margin + h
        # Grow the box by room to go round the free ends of every capsule that reaches into it,
        # a few rounds, as new capsules come in. A wall whose ends are all joined to others,
        # such as a boundary wall, adds nothing, so the box does not spread to the whole field.
        if not whole:
            for _ in range(_BOX_ROUNDS):
                grown = False
                for k in range(capsules.shape[1]):
                    if not mask[b, k]:
                        continue
                    r = capsules[b, k, 4] + reach
                    room = r + box_margin
                    t0, t1 = _clip_segment(
                        capsules[b, k, 0],
                        capsules[b, k, 1],
                        capsules[b, k, 2],
                        capsules[b, k, 3],
                        lo_x - r,
                        hi_x + r,
                        lo_y - r,
                        hi_y + r,
                    )
                    if t0 > t1:
                        continue
                    for e in range(2):
                        px, py = capsules[b, k, 2 * e], capsules[b, k, 2 * e + 1]
                        # An end joined to another capsule (a corner of the U, of the field)
                        # is no way round.
                        joined = False
                        for j in range(capsules.shape[1]):
                            if j != k and mask[b, j]:
                                gap = point_capsule_clearance(px, py, capsules[b, j], 0.0)
                                if gap < capsules[b, k, 4]:
                                    joined = True
                                    break
                        if joined:
                            continue
                        if (
                            px - room < lo_x - 1e-9
                            or px + room > hi_x + 1e-9
                            or py - room < lo_y - 1e-9
                            or py + room > hi_y + 1e-9
                        ):
                            grown = True
                        lo_x, hi_x = min(lo_x, px - room), max(hi_x, px + room)
                        lo_y, hi_y = min(lo_y, py - room), max(hi_y, py + room)
                if not grown:
                    break
        else:
            half = 0.5 * max_extent
            lo_x, hi_x = 0.5 * tx - half, 0.5 * tx + half
            lo_y, hi_y = 0.5 * ty - half, 0.5 * ty + half
        half = 0.5 * max_extent
        mid_x, mid_y = 0.5 * tx, 0.5 * ty
        lo_x, hi_x = max(lo_x, mid_x - half), min(hi_x, mid_x + half)
        lo_y, hi_y = max(lo_y, mid_y - half), min(hi_y, mid_y + half)
        nx = min(side, int(math.ceil((hi_x - lo_x) / h)) + 1)
        ny = min(side, int(math.ceil((hi_y - lo_y) / h)) + 1)
        ox, oy = lo_x, lo_y
        origin[b, 0], origin[b, 1] = ox, oy
        shape[b, 0], shape[b, 1] = nx, ny


# atan(t) ~ t * P(t^2) on [0, 1], P's coefficients from the constant term up: a least-squares
# fit within _ATAN_ERROR_RAD / 20 of atan (tests check the bound).
_ATAN_COEFFICIENTS = (
    0.9999992490884387,
    -0.33329538039584905,
    0.19943081197242776,
    -0.1389204123793516,
    0.09601656476174315,
    -0.05538169884048234,
    0.021509254846565844,
    -0.003960257385321865,
)
_ATAN_ERROR_RAD = 1e-6
"""Bound on the gap between :func:`_fast_atan2` and ``math.atan2`` (rad)."""


@njit(cache=True, error_model="numpy", inline="always")
def _fast_atan2(y: float, x: float) -> float:  # pragma: no cover - compiled
    """``atan2(y, x)`` within :data:`_ATAN_ERROR_RAD`, without branches, so that a loop of it
    compiles to vector instructions; not for ``x == y == 0``."""
    ax, ay = abs(x), abs(y)
    t = min(ax, ay) / max(ax, ay)
    c = _ATAN_COEFFICIENTS
    s = t * t
    s2 = s * s
    a = t * (
        (c[0] + s * c[1])
        + s2 * (c[2] + s * c[3])
        + s2 * s2 * ((c[4] + s * c[5]) + s2 * (c[6] + s * c[7]))
    )
    a = 0.5 * math.pi - a if ax < ay else a
    a = math.pi - a if x < 0.0 else a
    return math.copysign(a, y)


@njit(cache=True, error_model="numpy")
def _sight_bins(
    ox: float,
    oy: float,
    nx: int,
    ny: int,
    h: float,
    tx: float,
    ty: float,
    n_bins: int,
    distance: NDArray[np.float64],
    sight_bin: NDArray[np.int64],
) -> None:  # pragma: no cover - compiled
    """Each node's distance to the target and angle bin ``int((atan2(dy, dx) + pi) * n_bins /
    (2 pi))`` clamped to the bins, into padded arrays. The bin is read off :func:`_fast_atan2`
    where both ends of its error bound fall in one bin (the formula is monotone in the angle);
    next to a bin's edge it is :data:`_UNDECIDED`, left to :func:`_exact_sight_bin`."""
    scale = n_bins / (2.0 * math.pi)
    stride = nx + 2 * _PAD
    for iy in range(ny):
        dy = oy + iy * h - ty
        row = (iy + _PAD) * stride + _PAD
        for ix in range(nx):
            dx = ox + ix * h - tx
            distance[row + ix] = math.sqrt(dx * dx + dy * dy)
            a = _fast_atan2(dy, dx)
            low = min(max(int((a - _ATAN_ERROR_RAD + math.pi) * scale), 0), n_bins - 1)
            high = min(max(int((a + _ATAN_ERROR_RAD + math.pi) * scale), 0), n_bins - 1)
            decided = low == high and (dx != 0.0 or dy != 0.0)
            sight_bin[row + ix] = low if decided else _UNDECIDED


@njit(cache=True, error_model="numpy", inline="always")
def _exact_sight_bin(dx: float, dy: float, n_bins: int) -> int:  # pragma: no cover - compiled
    """The angle bin of a direction by ``math.atan2``."""
    return min(max(int((math.atan2(dy, dx) + math.pi) * (n_bins / (2.0 * math.pi))), 0), n_bins - 1)


@njit(cache=True, error_model="numpy")
def _classify(
    clearance: NDArray[np.float64],
    nx: int,
    ny: int,
    blocked_below: float,
    inside_below: float,
    margin: float,
    penalty: float,
    free: NDArray[np.bool_],
    fillable: NDArray[np.bool_],
    cost: NDArray[np.float64],
    sight_bin: NDArray[np.int64],
    free_out: NDArray[np.bool_],
) -> None:  # pragma: no cover - compiled
    """Each node's kind from its clearance, into padded arrays (``free_out`` is not padded):
    free from ``blocked_below``, else fillable from ``inside_below``, else inside a capsule,
    where no sight test is needed; and its cost factor, ``penalty`` within ``margin``."""
    stride = nx + 2 * _PAD
    for iy in range(ny):
        row = (iy + _PAD) * stride + _PAD
        for ix in range(nx):
            c = clearance[iy * nx + ix]
            node_free = c >= blocked_below
            node_fillable = (c < blocked_below) & (c >= inside_below)
            free[row + ix] = node_free
            free_out[iy, ix] = node_free
            fillable[row + ix] = node_fillable
            cost[row + ix] = penalty if c < margin else 1.0
            sight_bin[row + ix] = sight_bin[row + ix] if node_free | node_fillable else _NO_BIN


@njit(cache=True, error_model="numpy")
def _box_distances(
    nx: int,
    ny: int,
    h: float,
    x0: int,
    x1: int,
    y0: int,
    y1: int,
    in_box: NDArray[np.bool_],
    to_box: NDArray[np.float64],
) -> None:  # pragma: no cover - compiled
    """Which nodes lie in the node box ``x0..x1, y0..y1``, and each node's straight distance
    to it (m), into padded arrays."""
    stride = nx + 2 * _PAD
    for iy in range(ny):
        row = (iy + _PAD) * stride + _PAD
        in_rows = (y0 <= iy) & (iy <= y1)
        dy = max(y0 - iy, 0, iy - y1)
        for ix in range(nx):
            in_box[row + ix] = in_rows & (x0 <= ix) & (ix <= x1)
            dx = max(x0 - ix, 0, ix - x1)
            to_box[row + ix] = h * math.sqrt(dx * dx + dy * dy)


@njit(cache=True, error_model="numpy")
def _bin_directions(n_bins: int) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """Unit vectors ``(cos, sin)`` through the middle of each of ``n_bins`` angle bins from -pi."""
    bin_width = 2.0 * math.pi / n_bins
    bin_cos = np.empty(n_bins)
    bin_sin = np.empty(n_bins)
    for i in range(n_bins):
        bin_cos[i] = math.cos((i + 0.5) * bin_width - math.pi)
        bin_sin[i] = math.sin((i + 0.5) * bin_width - math.pi)
    return bin_cos, bin_sin


_BIN_COS, _BIN_SIN = _bin_directions(_SIGHT_BINS)


@njit(cache=True, error_model="numpy", inline="always")
def _bin_span(
    tx: float, ty: float, capsule: NDArray[np.float64], n_bins: int
) -> tuple[int, int]:  # pragma: no cover - compiled
    """The sight bins whose rays from ``(tx, ty)``, a point outside the capsule, can meet it:
    ``j`` from ``start`` to ``stop`` (inclusive; bin ``j % n_bins``), never more than every
    bin once. The capsule's extreme directions are its end discs' tangents, within
    ``asin(r / d)`` of the ends' directions, widened by a bin for the bins' width."""
    bin_width = 2.0 * math.pi / n_bins
    r = capsule[4]
    ax, ay = capsule[0] - tx, capsule[1] - ty
    bx, by = capsule[2] - tx, capsule[3] - ty
    da, db = math.sqrt(ax * ax + ay * ay), math.sqrt(bx * bx + by * by)
    first = math.atan2(ay, ax)
    width = (math.atan2(by, bx) - first + math.pi) % (2.0 * math.pi) - math.pi
    if width < 0.0:
        first, width = first + width, -width
    widen = math.asin(min(1.0, r / max(min(da, db), 1e-9))) + bin_width
    if width + 2.0 * widen >= math.pi:
        # The nearest point of the capsule may lie between the ends: scan every bin.
        return 0, n_bins - 1
    start = int(math.floor((first - widen + math.pi) / bin_width))
    stop = int(math.ceil((first + width + widen + math.pi) / bin_width))
    return start, min(stop, start + n_bins - 1)


@njit(cache=True, error_model="numpy")
def _fields_kernel(
    target_xy: NDArray[np.float64],
    capsules: NDArray[np.float64],
    mask: NDArray[np.bool_],
    needed: NDArray[np.bool_],
    robot_radius: float,
    desired: float,
    h: float,
    margin: float,
    penalty: float,
    origin: NDArray[np.float64],
    shape: NDArray[np.int64],
    status: NDArray[np.int64],
    watch: NDArray[np.float64],
    way_radius: float,
    sight_capsules: int,
    bin_cos: NDArray[np.float64],
    bin_sin: NDArray[np.float64],
    capacity: int,
    values: NDArray[np.float64],
    sees: NDArray[np.bool_],
    free_out: NDArray[np.bool_],
    clearance: NDArray[np.float64],
    field: NDArray[np.float64],
    cost: NDArray[np.float64],
    to_box: NDArray[np.float64],
    distance: NDArray[np.float64],
    keys: NDArray[np.float64],
    sight_bin: NDArray[np.int64],
    items: NDArray[np.int64],
    free: NDArray[np.bool_],
    fillable: NDArray[np.bool_],
    in_box: NDArray[np.bool_],
    state: NDArray[np.int8],
    opening: NDArray[np.uint8],
    edge: NDArray[np.uint8],
) -> None:  # pragma: no cover - compiled
    """Each needed row's field, into that row of ``values``, ``sees`` (cleared by the caller)
    and ``free_out``, through the work arrays that follow them (their contents on entry do not
    matter). The first ``sight_capsules`` capsules (the walls) decide which nodes are goals;
    all of them (the walls and the parked mates) block nodes. ``capacity`` is the heap's."""
    blocked_below = _FREE_CLEARANCE_CELLS * h
    # Centres this deep inside a capsule (its axis within radius + 0.6 h) form a band wider
    # than one grid step, which the 4-neighbour fill of blocked nodes cannot jump.
    inside_below = -robot_radius - 0.6 * h
    # The search's arrays carry a border of _PAD nodes that no move enters, so a move needs
    # no bounds test.
    n_bins = bin_cos.shape[0]
    hit = np.empty(n_bins)
    way = np.empty(n_bins)
    near_limit = np.empty(n_bins)
    far_limit = np.empty(n_bins)
    inflated = np.empty(5)
    clipped = np.empty(5)
    move_offsets = np.empty(_MOVES.shape[0], dtype=np.int64)
    move_steps = np.empty(_MOVES.shape[0])
    step_offsets = np.empty(_STEPS.shape[0], dtype=np.int64)
    step_steps = np.empty(_STEPS.shape[0])
    for m in range(_MOVES.shape[0]):
        move_steps[m] = h * _MOVE_LENGTHS[m] * 0.5
    for m in range(_STEPS.shape[0]):
        step_steps[m] = h * _STEP_LENGTHS[m] * 0.5
    for b in range(target_xy.shape[0]):
        if not needed[b]:
            continue
        tx, ty = target_xy[b, 0], target_xy[b, 1]
        ox, oy = origin[b, 0], origin[b, 1]
        nx, ny = shape[b, 0], shape[b, 1]
        stride = nx + 2 * _PAD
        for m in range(_MOVES.shape[0]):
            move_offsets[m] = _MOVES[m, 1] * stride + _MOVES[m, 0]
        for m in range(_STEPS.shape[0]):
            step_offsets[m] = _STEPS[m, 1] * stride + _STEPS[m, 0]
        reach = robot_radius + margin + h
        # Past this clearance a node compares with every threshold of the classification as
        # one with no capsule near does, so it needs no value.
        band = robot_radius + max(margin + h, blocked_below)
        clearance[: ny * nx] = np.inf
        for k in range(capsules.shape[1]):
            if not mask[b, k]:
                continue
            capsule = capsules[b, k]
            r = capsule[4] + reach
            x0 = max(0, int(math.floor((min(capsule[0], capsule[2]) - r - ox) / h)))
            x1 = min(nx - 1, int(math.ceil((max(capsule[0], capsule[2]) + r - ox) / h)))
            y0 = max(0, int(math.floor((min(capsule[1], capsule[3]) - r - oy) / h)))
            y1 = min(ny - 1, int(math.ceil((max(capsule[1], capsule[3]) + r - oy) / h)))
            _capsule_clearances(
                capsule, robot_radius, band, ox, oy, h, nx, x0, x1, y0, y1, clearance
            )

        # Line of sight from the target, binned by angle: the nearest capsule hit per bin, over
        # the bins each capsule spans as seen from the target.
        hit[:] = np.inf
        for k in range(sight_capsules):
            if not mask[b, k]:
                continue
            # Only the part of a capsule inside the grid's box can hide a node of the box from
            # the target (the box is convex), and a long boundary wall clipped spans few bins.
            capsule = clipped
            r = capsules[b, k, 4]
            t0, t1 = _clip_segment(
                capsules[b, k, 0],
                capsules[b, k, 1],
                capsules[b, k, 2],
                capsules[b, k, 3],
                ox - r,
                ox + (nx - 1) * h + r,
                oy - r,
                oy + (ny - 1) * h + r,
            )
            if t0 > t1:
                continue
            sx, sy = capsules[b, k, 2] - capsules[b, k, 0], capsules[b, k, 3] - capsules[b, k, 1]
            capsule[0] = capsules[b, k, 0] + t0 * sx
            capsule[1] = capsules[b, k, 1] + t0 * sy
            capsule[2] = capsules[b, k, 0] + t1 * sx
            capsule[3] = capsules[b, k, 1] + t1 * sy
            capsule[4] = r
            if point_capsule_clearance(tx, ty, capsule, 0.0) <= 0.0:
                hit[:] = 0.0
                continue
            start, stop = _bin_span(tx, ty, capsule, n_bins)
            for j in range(start, stop + 1):
                i = j % n_bins
                t = _ray_capsule_hit(tx, ty, bin_cos[i], bin_sin[i], capsule)
                if t < hit[i]:
                    hit[i] = t

        # The straight way out along each bin's ray from the ring, for the robot's disc: the
        # distance from the target at which the ray first comes within the robot's radius of
        # a capsule beyond the ring (the ring itself if it already is there).
        way[:] = np.inf
        if way_radius >= 0.0:
            for k in range(sight_capsules):
                if not mask[b, k]:
                    continue
                inflated[:4] = capsules[b, k, :4]
                inflated[4] = capsules[b, k, 4] + way_radius
                # Every ray outside the inflated capsule's span, as seen from the target, misses
                # it from the ring outwards too, and its ring point lies outside it.
                if point_capsule_clearance(tx, ty, inflated, 0.0) <= 0.0:
                    start, stop = 0, n_bins - 1
                else:
                    start, stop = _bin_span(tx, ty, inflated, n_bins)
                for j in range(start, stop + 1):
                    i = j % n_bins
                    px, py = tx + desired * bin_cos[i], ty + desired * bin_sin[i]
                    if point_capsule_clearance(px, py, inflated, 0.0) <= 0.0:
                        t = desired
                    else:
                        t = desired + _ray_capsule_hit(px, py, bin_cos[i], bin_sin[i], inflated)
                    if t < way[i]:
                        way[i] = t
        # A node on a bin's edge may be hidden in the next bin: take the nearer hit.
        for i in range(n_bins):
            nearest = min(hit[i], hit[(i + 1) % n_bins], hit[(i - 1) % n_bins])
            near_limit[i] = nearest
            far_limit[i] = min(nearest, way[i], way[(i + 1) % n_bins], way[(i - 1) % n_bins])

        padded = (ny + 2 * _PAD) * stride
        free[:padded] = False
        fillable[:padded] = False
        field[:padded] = np.inf
        state[:padded] = _FAR
        _sight_bins(ox, oy, nx, ny, h, tx, ty, n_bins, distance, sight_bin)
        _classify(
            clearance,
            nx,
            ny,
            blocked_below,
            inside_below,
            margin,
            penalty,
            free,
            fillable,
            cost,
            sight_bin,
            free_out[b],
        )
        sees_b = sees[b]
        goal = 0
        for iy in range(ny):
            row = (iy + _PAD) * stride + _PAD
            for ix in range(nx):
                p = row + ix
                i = sight_bin[p]
                if i == _NO_BIN:
                    continue
                if i == _UNDECIDED:
                    # Here, not in the loops above: under a branch there, the compiler would
                    # compute atan2 for every node.
                    i = _exact_sight_bin(ox + ix * h - tx, oy + iy * h - ty, n_bins)
                d = distance[p]
                if d <= (far_limit[i] if d > desired else near_limit[i]):
                    sees_b[iy, ix] = True
                    field[p] = abs(desired - d)
                    if free[p]:
                        state[p] = _KNOWN
                        goal += 1
                    else:
                        # In sight but blocked: exact for the look-up, and a start of the
                        # fill, never of the search through free space.
                        state[p] = _PENDING
        if goal == 0:
            status[b] = STATUS_NO_GOAL
            _unpad(field, nx, ny, values[b])
            continue
        rx = min(max(int(round(-ox / h)), 0), nx - 1)
        ry = min(max(int(round(-oy / h)), 0), ny - 1)
        if watch[b] < np.inf:
            cells = int(math.ceil(watch[b] / h)) + 1
            x0, x1 = max(rx - cells, 0), min(rx + cells, nx - 1)
            y0, y1 = max(ry - cells, 0), min(ry + cells, ny - 1)
        else:
            x0, x1, y0, y1 = 0, nx - 1, 0, ny - 1
        _box_distances(nx, ny, h, x0, x1, y0, y1, in_box, to_box)
        grid = (state, cost, in_box, to_box, nx, ny, keys, items, capacity, opening, edge)
        _dijkstra(field, free, move_offsets, move_steps, grid)
        for iy in range(ny):
            row = (iy + _PAD) * stride + _PAD
            for p in range(row, row + nx):
                if state[p] == _PENDING:
                    state[p] = _KNOWN
                elif state[p] == _TRIAL:
                    # Left by the early stop, outside the watched box: only an upper bound.
                    field[p] = np.inf
                    state[p] = _FAR
        # Blocked nodes are filled by single steps only, which cannot cross a capsule's core.
        _dijkstra(field, fillable, step_offsets, step_steps, grid)
        _unpad(field, nx, ny, values[b])
        status[b] = STATUS_OK if values[b, ry, rx] < np.inf else STATUS_UNREACHABLE


@njit(cache=True, error_model="numpy")
def _capsule_clearances(
    capsule: NDArray[np.float64],
    robot_radius: float,
    band: float,
    ox: float,
    oy: float,
    h: float,
    nx: int,
    x0: int,
    x1: int,
    y0: int,
    y1: int,
    clearance: NDArray[np.float64],
) -> None:  # pragma: no cover - compiled
    """Lower ``clearance`` (row-major, ``nx`` nodes a row) to each node's clearance from the
    capsule, over the nodes ``x0..x1, y0..y1`` within ``band`` of the capsule's surface (some
    beyond it may be lowered too): :func:`point_capsule_clearance`'s arithmetic, with its
    branch on the segment's length taken once and a store on every node, so that the rows
    compile to vector instructions. The classification reads the clearance only in
    comparisons, so which of two equal values is kept does not matter."""
    ax, ay, bx, by = capsule[0], capsule[1], capsule[2], capsule[3]
    radius = capsule[4]
    abx, aby = bx - ax, by - ay
    length_sq = abx * abx + aby * aby
    length = math.sqrt(length_sq)
    # A row's nodes within the band lie in the rectangle round the segment, ``reach`` from
    # its axis and past its ends; the box round a slanted wall holds many more.
    reach = radius + band
    ux, uy = (abx / length, aby / length) if length > 0.0 else (1.0, 0.0)
    for iy in range(y0, y1 + 1):
        apy = oy + iy * h - ay
        # The rectangle's two slabs across the row, as bounds on apx: along the axis,
        # -reach <= apx ux + apy uy <= length + reach; across, |apx uy - apy ux| <= reach.
        lo, hi = -np.inf, np.inf
        for c, q_lo, q_hi in (
            (ux, -reach - apy * uy, length + reach - apy * uy),
            (uy, apy * ux - reach, apy * ux + reach),
        ):
            if abs(c) > 1e-12:
                e0, e1 = q_lo / c, q_hi / c
                lo, hi = max(lo, min(e0, e1)), min(hi, max(e0, e1))
            elif q_lo > 0.0 or q_hi < 0.0:
                lo, hi = np.inf, -np.inf
        # A node either side of the bounds, against rounding.
        first = max(lo + ax - ox, (x0 - 1) * h)
        last = min(hi + ax - ox, (x1 + 1) * h)
        if first > last:
            continue
        r0 = max(x0, int(math.floor(first / h)) - 1)
        r1 = min(x1, int(math.ceil(last / h)) + 1)
        # A slice and an index from 0: the compiler then knows no index is negative (numba
        # wraps negative ones round), which its vectoriser needs.
        line = clearance[iy * nx + r0 : iy * nx + r1 + 1]
        if length_sq > 0.0:
            for j in range(line.shape[0]):
                apx = ox + (r0 + j) * h - ax
                t = (apx * abx + apy * aby) / length_sq
                t = t if t > 0.0 else 0.0
                t = t if t < 1.0 else 1.0
                dx, dy = apx - t * abx, apy - t * aby
                c = math.sqrt(dx * dx + dy * dy) - radius - robot_radius
                line[j] = c if c < line[j] else line[j]
        else:
            for j in range(line.shape[0]):
                apx = ox + (r0 + j) * h - ax
                c = math.sqrt(apx * apx + apy * apy) - radius - robot_radius
                line[j] = c if c < line[j] else line[j]


@njit(cache=True, error_model="numpy")
def _unpad(
    field: NDArray[np.float64], nx: int, ny: int, out: NDArray[np.float64]
) -> None:  # pragma: no cover - compiled
    """Copy the ``ny`` by ``nx`` nodes of a padded field into ``out``."""
    stride = nx + 2 * _PAD
    for iy in range(ny):
        row = (iy + _PAD) * stride + _PAD
        for ix in range(nx):
            out[iy, ix] = field[row + ix]


@njit(cache=True, error_model="numpy", inline="always")
def field_value(
    values: NDArray[np.float64],
    sees: NDArray[np.bool_],
    ox: float,
    oy: float,
    nx: int,
    ny: int,
    h: float,
    x: float,
    y: float,
    target_x: float,
    target_y: float,
    desired: float,
) -> float:  # pragma: no cover - compiled
    """The distance term at ``(x, y)`` from one robot's field (its row of the arrays).

    Where every corner of the cell sees the target, the straight term ``|D_val - d|`` itself;
    else the bilinear interpolation of the field, with unknown corners left out and the corners
    in sight holding the straight term at the point (at their own nodes they hold it exactly),
    so the term is continuous across the edge of a cell in sight and the ring's V is not cut to
    the nodes; the straight term where no corner is known.
    """
    dx, dy = target_x - x, target_y - y
    straight = abs(desired - math.sqrt(dx * dx + dy * dy))
    fx = (x - ox) / h
    fy = (y - oy) / h
    ix = int(math.floor(fx))
    iy = int(math.floor(fy))
    if ix < 0 or iy < 0 or ix >= nx - 1 or iy >= ny - 1:
        return straight
    if sees[iy, ix] and sees[iy, ix + 1] and sees[iy + 1, ix] and sees[iy + 1, ix + 1]:
        return straight
    wx, wy = fx - ix, fy - iy
    total = 0.0
    weight = 0.0
    for cy in range(2):
        for cx in range(2):
            v = values[iy + cy, ix + cx]
            if v < np.inf:
                w = (wx if cx else 1.0 - wx) * (wy if cy else 1.0 - wy)
                # A corner in sight holds the straight term at its node: at the point, the
                # straight term itself, so the ring's V is not cut to the nodes.
                total += w * (straight if sees[iy + cy, ix + cx] else v)
                weight += w
    if weight <= 1e-9:
        return straight
    return total / weight


@njit(cache=True, error_model="numpy")
def _values_kernel(
    points: NDArray[np.float64],
    values: NDArray[np.float64],
    sees: NDArray[np.bool_],
    origin: NDArray[np.float64],
    shape: NDArray[np.int64],
    status: NDArray[np.int64],
    h: float,
    target_xy: NDArray[np.float64],
    desired: float,
    out: NDArray[np.float64],
) -> None:  # pragma: no cover - compiled
    for b in range(points.shape[0]):
        for p in range(points.shape[1]):
            x, y = points[b, p, 0], points[b, p, 1]
            if status[b] == STATUS_OK:
                out[b, p] = field_value(
                    values[b],
                    sees[b],
                    origin[b, 0],
                    origin[b, 1],
                    shape[b, 0],
                    shape[b, 1],
                    h,
                    x,
                    y,
                    target_xy[b, 0],
                    target_xy[b, 1],
                    desired,
                )
            else:
                dx, dy = target_xy[b, 0] - x, target_xy[b, 1] - y
                out[b, p] = abs(desired - math.sqrt(dx * dx + dy * dy))
