"""Scenarios as data: the field, the robots' starts, the target and its motion, the obstacles.

A :class:`Scenario` is a frozen dataclass that users build in code or load from JSON
(:meth:`Scenario.from_json`, :meth:`Scenario.to_json`). It is validated on construction and every
error names the field at fault. Named scenarios live in :mod:`envs.scenarios`.
"""

from __future__ import annotations

import json
import math
from dataclasses import asdict, dataclass, field, fields
from pathlib import Path
from typing import Any, Literal

import numpy as np
from numpy.typing import NDArray

from envs.files import write_text_atomic
from envs.geometry import CAPSULE_WIDTH, capsule_clearance, polygon_edges_as_capsules
from envs.validation import is_real_number, require_integers

Point = tuple[float, float]

TARGET_MOTION_KINDS: tuple[str, ...] = (
    "static",
    "constant_velocity",
    "waypoints",
    "random_walk",
    "kicked",
)
"""static: stays put unless pushed; constant_velocity: holds a velocity and bounces off the field
edges; waypoints: visits points at a speed, cycling; random_walk: random accelerations with a speed
cap; kicked: starts with ``velocity_mps`` and rolls freely under floor friction."""

BOUNDARY_THICKNESS_M = 0.1
"""Thickness of the field's boundary walls, centred on the field edge (m)."""


def field_boundary_capsules(field_width_m: float, field_height_m: float) -> NDArray[np.float64]:
    """``(4, 5)`` the boundary walls of a field of this size centred on the origin, as capsules
    centred on the field edges."""
    hx, hy, r = field_width_m / 2, field_height_m / 2, BOUNDARY_THICKNESS_M / 2
    return np.array(
        [
            [-hx, -hy, hx, -hy, r],
            [hx, -hy, hx, hy, r],
            [hx, hy, -hx, hy, r],
            [-hx, hy, -hx, -hy, r],
        ]
    )


EVALUATION_START_JITTER_M = 0.3
"""How far (m) the evaluation commands, tables and benchmarks move each robot's start at a
reset, unless told otherwise: episodes of one scenario then differ by their seed. A
:class:`Scenario`'s own ``start_jitter_m`` stays 0, the starts exactly as written."""

MAX_PLACEMENT_TRIES = 200
"""Draws per robot start (jitter) or random obstacle before a reset gives up."""

MAX_FIELD_SIZE_M = 1000.0
"""Largest field width or height (m): positions, relative positions and squared distances then
stay far inside float32's range, the observation's dtype."""

MAX_TIME_LIMIT_S = 3600.0
"""Longest episode (s). The evaluator records every step of an episode (its metrics read hold
windows and the last seconds of the trajectory), so its memory grows with the episode's length;
one hour at the default 25 Hz is 90,000 steps."""

RANDOM_OBSTACLE_EDGE_MARGIN_M = 0.3
"""Free space kept between a random obstacle and the field's edge (m)."""


def _finite(*values: Any) -> bool:
    return all(map(is_real_number, values))


def _point(value: Any, where: str) -> Point:
    if isinstance(value, str | bytes | dict):
        raise ValueError(f"{where} must be a pair (x, y), got {value!r}")
    try:
        x, y = value
    except (TypeError, ValueError):
        raise ValueError(f"{where} must be a pair (x, y), got {value!r}") from None
    if not _finite(x, y):
        raise ValueError(f"{where} must be finite numbers, got {value!r}")
    return (float(x), float(y))


def _xy(point: NDArray[np.float64]) -> Point:
    return (float(point[0]), float(point[1]))


def _points(value: Any, where: str) -> tuple[Point, ...]:
    """A sequence of points, each checked by :func:`_point` (``where[i]`` names a bad one)."""
    if isinstance(value, str | bytes | dict) or not isinstance(value, list | tuple):
        raise ValueError(f"{where} must be a list of points (x, y), got {value!r}")
    return tuple(_point(p, f"{where}[{i}]") for i, p in enumerate(value))


def _segment_distance(
    p: NDArray[np.float64], q: NDArray[np.float64], a: NDArray[np.float64], b: NDArray[np.float64]
) -> float:
    """Distance between segments p-q and a-b (0 where they cross)."""
    if _segments_cross(p, q, a, b):
        return 0.0
    return float(
        min(
            _point_segment_distance(p, a, b),
            _point_segment_distance(q, a, b),
            _point_segment_distance(a, p, q),
            _point_segment_distance(b, p, q),
        )
    )


def _point_segment_distance(
    x: NDArray[np.float64], a: NDArray[np.float64], b: NDArray[np.float64]
) -> float:
    ab = b - a
    length_sq = float(ab @ ab)
    t = 0.0 if length_sq == 0.0 else min(1.0, max(0.0, float((x - a) @ ab) / length_sq))
    return float(np.hypot(*(x - a - t * ab)))


def _segments_cross(
    p: NDArray[np.float64], q: NDArray[np.float64], a: NDArray[np.float64], b: NDArray[np.float64]
) -> bool:
    def side(o: NDArray[np.float64], u: NDArray[np.float64], v: NDArray[np.float64]) -> float:
        return float((u[0] - o[0]) * (v[1] - o[1]) - (u[1] - o[1]) * (v[0] - o[0]))

    d1, d2 = side(a, b, p), side(a, b, q)
    d3, d4 = side(p, q, a), side(p, q, b)
    return d1 * d2 < 0 and d3 * d4 < 0


@dataclass(frozen=True, kw_only=True)
class RobotStart:
    """A robot's start pose in the world frame."""

    x: float
    """x (m)."""
    y: float
    """y (m)."""
    theta: float = 0.0
    """Heading (rad), 0 along +x."""

    def __post_init__(self) -> None:
        for name in ("x", "y", "theta"):
            if not _finite(getattr(self, name)):
                raise ValueError(
                    f"RobotStart.{name} must be a finite number, got {getattr(self, name)!r}"
                )


@dataclass(frozen=True, kw_only=True)
class Wall:
    """A straight wall: the capsule around segment a-b of the given thickness."""

    a: Point
    b: Point
    thickness_m: float = 0.1
    kind: Literal["wall"] = "wall"

    def __post_init__(self) -> None:
        object.__setattr__(self, "a", _point(self.a, "Wall.a"))
        object.__setattr__(self, "b", _point(self.b, "Wall.b"))
        if not _finite(self.thickness_m) or self.thickness_m <= 0:
            raise ValueError(f"Wall.thickness_m must be positive, got {self.thickness_m!r}")

    @property
    def thinnest_m(self) -> float:
        """The obstacle's smallest extent, what a body must not cross in one substep (m)."""
        return float(self.thickness_m)

    def capsules(self) -> NDArray[np.float64]:
        return np.array([[*self.a, *self.b, self.thickness_m / 2.0]])


@dataclass(frozen=True, kw_only=True)
class Disc:
    """A round pillar."""

    center: Point
    radius_m: float
    kind: Literal["disc"] = "disc"

    def __post_init__(self) -> None:
        object.__setattr__(self, "center", _point(self.center, "Disc.center"))
        if not _finite(self.radius_m) or self.radius_m <= 0:
            raise ValueError(f"Disc.radius_m must be positive, got {self.radius_m!r}")

    @property
    def thinnest_m(self) -> float:
        """The obstacle's smallest extent, what a body must not cross in one substep (m)."""
        return 2.0 * float(self.radius_m)

    def capsules(self) -> NDArray[np.float64]:
        return np.array([[*self.center, *self.center, self.radius_m]])


@dataclass(frozen=True, kw_only=True)
class Polygon:
    """A convex polygon, vertices in counter-clockwise or clockwise order."""

    vertices: tuple[Point, ...]
    kind: Literal["polygon"] = "polygon"

    def __post_init__(self) -> None:
        vertices = _points(self.vertices, "Polygon.vertices")
        object.__setattr__(self, "vertices", vertices)
        if len(vertices) < 3:
            raise ValueError(f"Polygon.vertices needs at least 3 points, got {len(vertices)}")
        v = np.asarray(vertices)
        edges = np.roll(v, -1, axis=0) - v
        following = np.roll(edges, -1, axis=0)
        cross = edges[:, 0] * following[:, 1] - edges[:, 1] * following[:, 0]
        if not (np.all(cross > 1e-12) or np.all(cross < -1e-12)):
            raise ValueError("Polygon.vertices must describe a convex polygon with non-zero area")
        # Turns of one sign also describe stars (a pentagram turns twice): pymunk would build
        # their convex hull while the capsules and contains() follow the star's edges.
        dot = edges[:, 0] * following[:, 0] + edges[:, 1] * following[:, 1]
        winding = float(np.sum(np.arctan2(cross, dot))) / (2.0 * math.pi)
        if abs(abs(winding) - 1.0) > 1e-6:
            raise ValueError(
                "Polygon.vertices must go round once (winding number +-1), got winding number "
                f"{winding:.0f}: the edges cross each other"
            )

    @property
    def thinnest_m(self) -> float:
        """The polygon's width: the smallest distance between parallel lines enclosing it (m).

        For a convex polygon it is reached with one line along an edge."""
        v = np.asarray(self.vertices)
        edges = np.roll(v, -1, axis=0) - v
        normals = np.stack([-edges[:, 1], edges[:, 0]], axis=1) / np.hypot(*edges.T)[:, None]
        heights = np.abs((v[None, :, :] - v[:, None, :]) @ normals[:, :, None])[..., 0]
        return float(heights.max(axis=1).min())

    def capsules(self) -> NDArray[np.float64]:
        return polygon_edges_as_capsules(np.asarray(self.vertices))

    def contains(self, point: NDArray[np.float64]) -> bool:
        v = np.asarray(self.vertices)
        edges = np.roll(v, -1, axis=0) - v
        rel = np.asarray(point) - v
        cross = edges[:, 0] * rel[:, 1] - edges[:, 1] * rel[:, 0]
        return bool(np.all(cross > 0) or np.all(cross < 0))


Obstacle = Wall | Disc | Polygon
OBSTACLE_TYPES: dict[str, type[Wall] | type[Disc] | type[Polygon]] = {
    "wall": Wall,
    "disc": Disc,
    "polygon": Polygon,
}


@dataclass(frozen=True, kw_only=True)
class MovingObstacle:
    """A disc that moves along a scripted path of waypoints at constant speed."""

    radius_m: float
    path: tuple[Point, ...]
    speed_mps: float = 0.3
    mode: Literal["loop", "pingpong"] = "pingpong"
    """``loop`` goes from the last waypoint back to the first; ``pingpong`` reverses."""

    def __post_init__(self) -> None:
        path = _points(self.path, "MovingObstacle.path")
        object.__setattr__(self, "path", path)
        if not path:
            raise ValueError("MovingObstacle.path needs at least one waypoint")
        if not _finite(self.radius_m) or self.radius_m <= 0:
            raise ValueError(f"MovingObstacle.radius_m must be positive, got {self.radius_m!r}")
        if not _finite(self.speed_mps) or self.speed_mps < 0:
            raise ValueError(
                f"MovingObstacle.speed_mps must be non-negative, got {self.speed_mps!r}"
            )
        if not isinstance(self.mode, str) or self.mode not in ("loop", "pingpong"):
            raise ValueError(f"MovingObstacle.mode must be 'loop' or 'pingpong', got {self.mode!r}")

    def swept_capsules(self) -> NDArray[np.float64]:
        """Capsules ``(S, 5)`` covering every place the disc goes: its path's legs, radius
        ``radius_m`` (one capsule for a single waypoint)."""
        path = np.asarray(self.path, dtype=np.float64)
        if len(path) == 1:
            ends = np.concatenate([path, path], axis=1)
        else:
            following = np.roll(path, -1, axis=0)
            ends = np.concatenate([path, following], axis=1)
            if self.mode == "pingpong":
                ends = ends[:-1]
        return np.concatenate([ends, np.full((len(ends), 1), float(self.radius_m))], axis=1)


@dataclass(frozen=True, kw_only=True)
class TargetMotion:
    """How the target moves; see :data:`TARGET_MOTION_KINDS`."""

    kind: str = "static"
    velocity_mps: Point = (0.0, 0.0)
    """Initial (and, for constant_velocity, held) velocity (m/s)."""
    waypoints: tuple[Point, ...] = ()
    """Points visited in order by the waypoints motion, cycling (m)."""
    speed_mps: float = 0.5
    """Speed along the waypoints (m/s)."""
    accel_std_mps2: float = 0.5
    """Standard deviation of the random walk's acceleration (m/s^2)."""
    max_speed_mps: float = 1.0
    """Speed cap of the random walk (m/s)."""
    bounce_half_extent_m: Point | None = None
    """Half sizes ``(x, y)`` of the box, centred on the origin, that the constant-velocity and
    random-walk target bounces in (m); None: the whole field inside its boundary walls."""

    def __post_init__(self) -> None:
        if not isinstance(self.kind, str) or self.kind not in TARGET_MOTION_KINDS:
            raise ValueError(
                f"TargetMotion.kind must be one of {TARGET_MOTION_KINDS}, got {self.kind!r}"
            )
        object.__setattr__(
            self, "velocity_mps", _point(self.velocity_mps, "TargetMotion.velocity_mps")
        )
        waypoints = _points(self.waypoints, "TargetMotion.waypoints")
        object.__setattr__(self, "waypoints", waypoints)
        if self.kind == "waypoints" and not waypoints:
            raise ValueError("TargetMotion.waypoints must not be empty for kind 'waypoints'")
        if self.bounce_half_extent_m is not None:
            extent = _point(self.bounce_half_extent_m, "TargetMotion.bounce_half_extent_m")
            if min(extent) <= 0:
                raise ValueError(
                    f"TargetMotion.bounce_half_extent_m must be positive, got {extent!r}"
                )
            object.__setattr__(self, "bounce_half_extent_m", extent)
        for name in ("speed_mps", "accel_std_mps2", "max_speed_mps"):
            value = getattr(self, name)
            if not _finite(value) or value < 0:
                raise ValueError(f"TargetMotion.{name} must be non-negative, got {value!r}")

    @property
    def top_speed_mps(self) -> float:
        """The fastest this motion drives the ball by itself (m/s); pushes come on top."""
        start = float(np.hypot(*self.velocity_mps))
        return {
            "static": 0.0,
            "waypoints": float(self.speed_mps),
            "random_walk": max(start, float(self.max_speed_mps)),
        }.get(self.kind, start)


@dataclass(frozen=True, kw_only=True)
class RandomObstacles:
    """Discs drawn at every reset from the reset seed (the ``cluttered`` scenario)."""

    count: int
    radius_min_m: float = 0.15
    radius_max_m: float = 0.35
    clearance_m: float = 0.4
    """Minimum free space kept between a drawn disc and any robot start, the target, or another
    obstacle (m)."""

    def __post_init__(self) -> None:
        if isinstance(self.count, bool) or not isinstance(self.count, int) or self.count < 0:
            raise ValueError(
                f"RandomObstacles.count must be a non-negative integer, got {self.count!r}"
            )
        if not _finite(self.radius_min_m, self.radius_max_m) or not (
            0 < self.radius_min_m <= self.radius_max_m
        ):
            raise ValueError(
                "RandomObstacles.radius_min_m and radius_max_m must satisfy 0 < min <= max, "
                f"got {self.radius_min_m!r}, {self.radius_max_m!r}"
            )
        if not _finite(self.clearance_m) or self.clearance_m < 0:
            raise ValueError(
                f"RandomObstacles.clearance_m must be non-negative, got {self.clearance_m!r}"
            )


@dataclass(frozen=True, kw_only=True)
class RandomMaze:
    """Walls on the edges of a lattice of cells over the field, drawn at every reset from the
    reset seed (the ``maze`` scenario).

    Every interior edge of the ``columns`` x ``rows`` lattice holds a wall. The edges of a random
    spanning tree of the cells, and ``extra_doors`` more, get a door of ``door_width_m`` at a
    random place along the edge, so every cell is connected to every other: the maze is always
    solvable for a robot that fits through a door.
    """

    columns: int = 3
    """Cells along x."""
    rows: int = 2
    """Cells along y."""
    door_width_m: float = 1.4
    """Width of each door (m)."""
    extra_doors: int = 1
    """Doors beyond the spanning tree's, which make loops."""
    thickness_m: float = 0.1
    """Wall thickness (m)."""
    door_end_clearance_m: float = 0.3
    """Least wall kept between a door and the end of its edge (m)."""

    def __post_init__(self) -> None:
        require_integers(self, ("columns", "rows"), 1)
        require_integers(self, ("extra_doors",), 0)
        for name in ("door_width_m", "thickness_m"):
            value = getattr(self, name)
            if not _finite(value) or value <= 0:
                raise ValueError(f"RandomMaze.{name} must be positive, got {value!r}")
        if not _finite(self.door_end_clearance_m) or self.door_end_clearance_m < 0:
            raise ValueError(
                "RandomMaze.door_end_clearance_m must be non-negative, got "
                f"{self.door_end_clearance_m!r}"
            )

    def edges(self, width_m: float, height_m: float) -> list[tuple[int, int, Point, Point]]:
        """Interior edges ``(cell, cell, a, b)`` of the lattice over a field of this size."""
        cw, ch = width_m / self.columns, height_m / self.rows
        x0, y0 = -width_m / 2, -height_m / 2
        out = []
        for r in range(self.rows):
            for c in range(self.columns):
                cell = r * self.columns + c
                if c + 1 < self.columns:
                    x = x0 + (c + 1) * cw
                    out.append((cell, cell + 1, (x, y0 + r * ch), (x, y0 + (r + 1) * ch)))
                if r + 1 < self.rows:
                    y = y0 + (r + 1) * ch
                    out.append(
                        (cell, cell + self.columns, (x0 + c * cw, y), (x0 + (c + 1) * cw, y))
                    )
        return out

    def draw(self, width_m: float, height_m: float, rng: np.random.Generator) -> tuple[Wall, ...]:
        """The walls of one maze over a field of this size, drawn from ``rng``."""
        edges = self.edges(width_m, height_m)
        cells = self.columns * self.rows
        # A random spanning tree: Kruskal's algorithm over the edges in a random order.
        parent = list(range(cells))

        def root(i: int) -> int:
            while parent[i] != i:
                parent[i] = parent[parent[i]]
                i = parent[i]
            return i

        doors = np.zeros(len(edges), dtype=bool)
        order = rng.permutation(len(edges))
        for e in order:
            first, second = root(edges[e][0]), root(edges[e][1])
            if first != second:
                parent[first] = second
                doors[e] = True
        closed = np.flatnonzero(~doors)
        extra = rng.permutation(closed)[: self.extra_doors]
        doors[extra] = True
        walls: list[Wall] = []
        for e, (_, _, a, b) in enumerate(edges):
            pa, pb = np.asarray(a), np.asarray(b)
            length = float(np.hypot(*(pb - pa)))
            if not doors[e]:
                walls.append(Wall(a=a, b=b, thickness_m=self.thickness_m))
                continue
            lo = self.door_end_clearance_m + self.door_width_m / 2
            centre = rng.uniform(lo, max(lo, length - lo))
            unit = (pb - pa) / length
            start, stop = centre - self.door_width_m / 2, centre + self.door_width_m / 2
            for t0, t1 in ((0.0, start), (stop, length)):
                if t1 - t0 > 1e-9:
                    p, q = pa + t0 * unit, pa + t1 * unit
                    walls.append(
                        Wall(
                            a=(float(p[0]), float(p[1])),
                            b=(float(q[0]), float(q[1])),
                            thickness_m=self.thickness_m,
                        )
                    )
        return tuple(walls)


@dataclass(frozen=True, kw_only=True)
class Scenario:
    """One tracking task. Validated on construction; errors name the field."""

    name: str = "custom"
    field_width_m: float = 8.0
    """Field size along x, centred on the origin (m)."""
    field_height_m: float = 6.0
    """Field size along y, centred on the origin (m)."""
    robots: tuple[RobotStart, ...] = ()
    target_start: Point = (0.0, 0.0)
    target_motion: TargetMotion = field(default_factory=TargetMotion)
    obstacles: tuple[Obstacle, ...] = ()
    moving_obstacles: tuple[MovingObstacle, ...] = ()
    random_obstacles: RandomObstacles | None = None
    random_maze: RandomMaze | None = None
    time_limit_s: float = 30.0
    """Episodes are truncated at this time (s)."""
    start_jitter_m: float = 0.0
    """Robot starts move by up to this distance at each reset, drawn from the reset seed (m)."""
    robot_radius_m: float = 0.25
    target_radius_m: float = 0.11

    def __post_init__(self) -> None:
        if not isinstance(self.name, str) or not self.name:
            raise ValueError(f"Scenario.name must be a non-empty string, got {self.name!r}")
        limits = {
            "field_width_m": MAX_FIELD_SIZE_M,
            "field_height_m": MAX_FIELD_SIZE_M,
            "time_limit_s": MAX_TIME_LIMIT_S,
        }
        for name in (
            "field_width_m",
            "field_height_m",
            "time_limit_s",
            "robot_radius_m",
            "target_radius_m",
        ):
            value = getattr(self, name)
            if not _finite(value) or value <= 0:
                raise ValueError(f"Scenario.{name} must be a positive number, got {value!r}")
            if name in limits and value > limits[name]:
                raise ValueError(f"Scenario.{name} must be at most {limits[name]}, got {value!r}")
        if not _finite(self.start_jitter_m) or self.start_jitter_m < 0:
            raise ValueError(
                f"Scenario.start_jitter_m must be non-negative, got {self.start_jitter_m!r}"
            )
        for name in ("robots", "obstacles", "moving_obstacles"):
            value = getattr(self, name)
            if not isinstance(value, list | tuple):
                raise ValueError(f"Scenario.{name} must be a tuple, got {value!r}")
            object.__setattr__(self, name, tuple(value))
        object.__setattr__(self, "target_start", _point(self.target_start, "Scenario.target_start"))
        if not self.robots:
            raise ValueError("Scenario.robots must hold at least one RobotStart")
        for i, robot in enumerate(self.robots):
            if not isinstance(robot, RobotStart):
                raise ValueError(f"Scenario.robots[{i}] must be a RobotStart, got {robot!r}")
        if self.random_maze is not None and not isinstance(self.random_maze, RandomMaze):
            raise ValueError(f"Scenario.random_maze must be a RandomMaze, got {self.random_maze!r}")
        for i, obstacle in enumerate(self.obstacles):
            if not isinstance(obstacle, Wall | Disc | Polygon):
                raise ValueError(
                    f"Scenario.obstacles[{i}] must be a Wall, Disc or Polygon, got {obstacle!r}"
                )
        for i, mover in enumerate(self.moving_obstacles):
            if not isinstance(mover, MovingObstacle):
                raise ValueError(
                    f"Scenario.moving_obstacles[{i}] must be a MovingObstacle, got {mover!r}"
                )
        if not isinstance(self.target_motion, TargetMotion):
            raise ValueError(
                f"Scenario.target_motion must be a TargetMotion, got {self.target_motion!r}"
            )
        if self.random_obstacles is not None and not isinstance(
            self.random_obstacles, RandomObstacles
        ):
            raise ValueError(
                "Scenario.random_obstacles must be a RandomObstacles or None, got "
                f"{self.random_obstacles!r}"
            )
        problem = self._layout_problem() or self.placement_problem(
            np.array([[r.x, r.y] for r in self.robots]), np.asarray(self.target_start)
        )
        if problem:
            raise ValueError(problem)

    def _layout_problem(self) -> str | None:
        """Why the obstacles, the ball's path or the movers' paths do not fit the field."""
        hx, hy = self.field_width_m / 2, self.field_height_m / 2

        def outside(points: Any, margin: float = 0.0) -> bool:
            xy = np.abs(np.asarray(points, dtype=np.float64).reshape(-1, 2))
            return bool(np.any(xy[:, 0] > hx - margin) or np.any(xy[:, 1] > hy - margin))

        for i, obstacle in enumerate(self.obstacles):
            points = {
                Wall: lambda o: (o.a, o.b),
                Disc: lambda o: (o.center,),
                Polygon: lambda o: o.vertices,
            }[type(obstacle)](obstacle)
            if outside(points):
                return f"Scenario.obstacles[{i}] {obstacle!r} reaches outside the field"
        # Where the ball's centre can be: inside the boundary walls.
        ball_margin = BOUNDARY_THICKNESS_M / 2 + self.target_radius_m
        if outside(self.target_motion.waypoints, ball_margin):
            return (
                f"Scenario.target_motion.waypoints {self.target_motion.waypoints} leave the field "
                f"(the ball's centre must stay {ball_margin} m inside its edges)"
            )
        spec = self.random_obstacles
        if spec is not None:
            room = min(hx, hy) - RANDOM_OBSTACLE_EDGE_MARGIN_M
            if spec.count > 0 and spec.radius_max_m > room:
                return (
                    f"Scenario.random_obstacles.radius_max_m {spec.radius_max_m} does not fit the "
                    f"field: at most {room:g} m (half the smaller field side less "
                    f"{RANDOM_OBSTACLE_EDGE_MARGIN_M} m)"
                )
        return self._mover_problem()

    def _mover_problem(self) -> str | None:
        """Why a moving obstacle's path is not safe: out of the field, or so near an obstacle or
        another path that it could crush a robot or the ball (kinematic bodies push with
        unbounded force, and a body pressed deeper than its radius is pushed out on the far
        side)."""
        hx, hy = self.field_width_m / 2, self.field_height_m / 2
        static = self.static_capsules()
        polygons = [o for o in self.obstacles if isinstance(o, Polygon)]
        room = max(self.robot_radius_m, self.target_radius_m)
        swept = [m.swept_capsules() for m in self.moving_obstacles]
        for i, (mover, capsules) in enumerate(zip(self.moving_obstacles, swept, strict=True)):
            where = f"Scenario.moving_obstacles[{i}].path"
            margin = BOUNDARY_THICKNESS_M / 2 + mover.radius_m
            path = np.asarray(mover.path)
            if np.any(np.abs(path[:, 0]) > hx - margin) or np.any(np.abs(path[:, 1]) > hy - margin):
                return f"{where} {mover.path} leaves the field"
            if any(p.contains(point) for p in polygons for point in path):
                return f"{where} {mover.path} enters a polygon obstacle"
            others = np.concatenate([static, *swept[:i]], axis=0)
            for leg in capsules:
                for other in others:
                    gap = (
                        _segment_distance(leg[0:2], leg[2:4], other[0:2], other[2:4])
                        - leg[4]
                        - other[4]
                    )
                    if gap < room:
                        return (
                            f"{where} {mover.path} comes {gap:.3g} m from an obstacle or another "
                            f"moving obstacle's path: leave at least {room} m (the larger of "
                            "Scenario.robot_radius_m and target_radius_m) so that nothing can "
                            "be crushed through it"
                        )
        return None

    @property
    def n_robots(self) -> int:
        return len(self.robots)

    def capsule_count(self) -> int:
        """Capsules of the world at every reset: static ones, boundary, random discs, movers."""
        random_discs = 0 if self.random_obstacles is None else self.random_obstacles.count
        return len(self.static_capsules()) + random_discs + len(self.moving_obstacles)

    def static_capsules(self, include_boundary: bool = True) -> NDArray[np.float64]:
        """Capsules ``(K, 5)`` of the static obstacles, and of the field boundary walls."""
        parts = [o.capsules() for o in self.obstacles]
        if include_boundary:
            parts.append(self.boundary_capsules())
        return np.concatenate(parts, axis=0) if parts else np.zeros((0, CAPSULE_WIDTH))

    def mover_start_capsules(self) -> NDArray[np.float64]:
        """Capsules ``(M, 5)`` of the moving obstacles at their start positions."""
        return np.array(
            [[*m.path[0], *m.path[0], m.radius_m] for m in self.moving_obstacles]
        ).reshape(-1, CAPSULE_WIDTH)

    def boundary_capsules(self) -> NDArray[np.float64]:
        """The four boundary walls, centred on the field edges."""
        return field_boundary_capsules(self.field_width_m, self.field_height_m)

    def placement_problem(
        self,
        robot_xy: NDArray[np.float64],
        target_xy: NDArray[np.float64],
        extra_capsules: NDArray[np.float64] | None = None,
    ) -> str | None:
        """Why these robot and target positions are not a valid start, or ``None`` if they are."""
        capsules = np.concatenate([self.static_capsules(), self.mover_start_capsules()], axis=0)
        if extra_capsules is not None:
            capsules = np.concatenate([capsules, extra_capsules], axis=0)
        polygons = [o for o in self.obstacles if isinstance(o, Polygon)]
        hx, hy = self.field_width_m / 2, self.field_height_m / 2
        for i, xy in enumerate(robot_xy):
            if abs(xy[0]) > hx or abs(xy[1]) > hy:
                return f"Scenario.robots[{i}] start {_xy(xy)} is outside the field"
            clearance = capsule_clearance(xy, capsules, self.robot_radius_m)
            if np.any(clearance < 0) or any(p.contains(xy) for p in polygons):
                return f"Scenario.robots[{i}] start {_xy(xy)} is inside or touching an obstacle"
            for j in range(i):
                if np.hypot(*(xy - robot_xy[j])) < 2 * self.robot_radius_m:
                    return f"Scenario.robots[{i}] start {_xy(xy)} overlaps robots[{j}]"
            if np.hypot(*(xy - target_xy)) < self.robot_radius_m + self.target_radius_m:
                return f"Scenario.robots[{i}] start {_xy(xy)} overlaps the target"
        if abs(target_xy[0]) > hx or abs(target_xy[1]) > hy:
            return f"Scenario.target_start {_xy(target_xy)} is outside the field"
        clearance = capsule_clearance(target_xy, capsules, self.target_radius_m)
        if np.any(clearance < 0) or any(p.contains(target_xy) for p in polygons):
            return f"Scenario.target_start {_xy(target_xy)} is inside or touching an obstacle"
        return None

    def draw_start(
        self, rng: np.random.Generator
    ) -> tuple[NDArray[np.float64], NDArray[np.float64], tuple[Disc | Wall, ...]]:
        """Robot starts ``(N, 2)``, headings ``(N,)`` and random obstacles of one episode (maze
        walls, discs), drawn from ``rng`` (the start jitter first, then the maze, then the discs),
        as every reset draws them."""
        base = np.array([[r.x, r.y] for r in self.robots])
        theta = np.array([r.theta for r in self.robots])
        target = np.asarray(self.target_start)
        xy = base
        if self.start_jitter_m > 0:
            for _ in range(MAX_PLACEMENT_TRIES):
                radius = self.start_jitter_m * np.sqrt(rng.random(len(base)))
                angle = rng.uniform(0.0, 2 * np.pi, len(base))
                xy = base + np.stack([radius * np.cos(angle), radius * np.sin(angle)], axis=1)
                if self.placement_problem(xy, target) is None:
                    break
            else:
                raise ValueError(
                    f"could not place the robots of {self.name!r} with "
                    f"Scenario.start_jitter_m={self.start_jitter_m} in {MAX_PLACEMENT_TRIES} "
                    "tries: the starts leave too little room; lower it"
                )
        discs: list[Disc | Wall] = []
        if self.random_maze is not None:
            # Drawn only for maze scenarios, so no other scenario's random stream moves.
            walls = self.random_maze.draw(self.field_width_m, self.field_height_m, rng)
            problem = self.placement_problem(
                xy, target, np.concatenate([w.capsules() for w in walls], axis=0)
            )
            if problem:
                raise RuntimeError(f"the maze of {self.name!r} blocks a start: {problem}")
            discs.extend(walls)
        spec = self.random_obstacles
        if spec is not None:
            hx, hy = self.field_width_m / 2, self.field_height_m / 2
            keep_clear = np.concatenate([xy, target[None]], axis=0)
            clear_radius = np.array([self.robot_radius_m] * len(xy) + [self.target_radius_m])
            static_capsules = np.concatenate(
                [self.static_capsules(), self.mover_start_capsules()], axis=0
            )
            # Room for a robot or the ball between a disc and a mover's path, as
            # Scenario._mover_problem keeps between the paths and the fixed obstacles.
            swept = np.concatenate(
                [m.swept_capsules() for m in self.moving_obstacles] or [np.zeros((0, 5))]
            )
            swept_clearance = max(spec.clearance_m, self.robot_radius_m, self.target_radius_m)
            margin = RANDOM_OBSTACLE_EDGE_MARGIN_M
            for _ in range(spec.count):
                for _ in range(MAX_PLACEMENT_TRIES):
                    r = rng.uniform(spec.radius_min_m, spec.radius_max_m)
                    c = rng.uniform(
                        [-hx + r + margin, -hy + r + margin], [hx - r - margin, hy - r - margin]
                    )
                    gaps = np.hypot(*(keep_clear - c).T) - clear_radius - r
                    others = [
                        np.hypot(*(c - np.asarray(d.center))) - d.radius_m - r
                        for d in discs
                        if isinstance(d, Disc)
                    ]
                    static = capsule_clearance(c, static_capsules, r)
                    if (
                        np.all(gaps >= spec.clearance_m)
                        and all(g >= spec.clearance_m for g in others)
                        and np.all(static >= spec.clearance_m)
                        and np.all(capsule_clearance(c, swept, r) >= swept_clearance)
                    ):
                        discs.append(Disc(center=(float(c[0]), float(c[1])), radius_m=float(r)))
                        break
                else:
                    raise ValueError(
                        f"could not place Scenario.random_obstacles.count={spec.count} random "
                        f"obstacles in {self.name!r} in {MAX_PLACEMENT_TRIES} tries each: "
                        "lower the count, radius_max_m or clearance_m"
                    )
        return xy, theta, tuple(discs)

    def to_dict(self) -> dict[str, Any]:
        """A JSON-ready dict; :meth:`from_dict` reads it back."""
        return asdict(self)

    @classmethod
    def from_dict(cls, data: dict[str, Any]) -> Scenario:
        """Build a Scenario from :meth:`to_dict` output or hand-written JSON."""
        _check_fields(cls, data, "Scenario")
        for name in ("robots", "obstacles", "moving_obstacles"):
            if not isinstance(data.get(name, []), list | tuple):
                raise ValueError(f"Scenario.{name} must be a list, got {data[name]!r}")
        values = dict(data)
        values["robots"] = tuple(
            _build(RobotStart, r, f"Scenario.robots[{i}]")
            for i, r in enumerate(data.get("robots", ()))
        )
        obstacles = []
        for i, o in enumerate(data.get("obstacles", ())):
            kind = o.get("kind") if isinstance(o, dict) else None
            if not isinstance(kind, str) or kind not in OBSTACLE_TYPES:
                raise ValueError(
                    f"Scenario.obstacles[{i}].kind must be one of {sorted(OBSTACLE_TYPES)}, "
                    f"got {kind!r}"
                )
            obstacles.append(_build(OBSTACLE_TYPES[kind], o, f"Scenario.obstacles[{i}]"))
        values["obstacles"] = tuple(obstacles)
        values["moving_obstacles"] = tuple(
            _build(MovingObstacle, m, f"Scenario.moving_obstacles[{i}]")
            for i, m in enumerate(data.get("moving_obstacles", ()))
        )
        if "target_motion" in data:
            values["target_motion"] = _build(
                TargetMotion, data["target_motion"], "Scenario.target_motion"
            )
        if data.get("random_maze") is not None:
            values["random_maze"] = _build(RandomMaze, data["random_maze"], "Scenario.random_maze")
        if data.get("random_obstacles") is not None:
            values["random_obstacles"] = _build(
                RandomObstacles, data["random_obstacles"], "Scenario.random_obstacles"
            )
        return cls(**values)

    def to_json(self, path: str | Path) -> None:
        """Write the scenario as JSON."""
        write_text_atomic(path, json.dumps(self.to_dict(), indent=2) + "\n")

    @classmethod
    def from_json(cls, path: str | Path) -> Scenario:
        """Read a scenario written by :meth:`to_json` (or by hand).

        Raises:
            FileNotFoundError: no such file.
            ValueError: not a file, not UTF-8, not JSON (or nested too deeply), or not a valid
                scenario; the message names the path or the field.
        """
        path = Path(path)
        if not path.exists():
            raise FileNotFoundError(f"no scenario file at {path}")
        if not path.is_file():
            raise ValueError(f"{path} is not a file: give the path of a scenario JSON file")
        try:
            data = json.loads(path.read_bytes().decode("utf-8"))
        except UnicodeDecodeError as error:
            raise ValueError(
                f"{path}: not UTF-8 text ({error.reason} at byte {error.start})"
            ) from None
        except RecursionError:
            raise ValueError(f"{path}: JSON nested too deeply to be a scenario") from None
        except ValueError as error:  # json.JSONDecodeError, or an integer with too many digits
            raise ValueError(f"{path}: not valid JSON ({error})") from None
        return cls.from_dict(data)


def _check_fields(kind: type, data: Any, where: str) -> None:
    """Raise ``ValueError`` naming ``where`` unless ``data`` is a dict of ``kind``'s fields."""
    if not isinstance(data, dict):
        raise ValueError(f"{where} must be a JSON object, got {data!r}")
    known = {f.name for f in fields(kind)}
    unknown = sorted(set(data) - known)
    if unknown:
        raise ValueError(f"{where} has no field(s) {unknown}; known fields: {sorted(known)}")


def _build(kind: type, data: Any, where: str) -> Any:
    _check_fields(kind, data, where)
    try:
        return kind(**data)
    except (TypeError, ValueError) as error:
        raise ValueError(f"{where}: {error}") from None
