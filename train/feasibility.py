"""Can the convergence test be met at all? A brute-force search over layouts on the ring.

A scenario is solvable as drawn when the team can stand on the ring of D_val round the target in
a layout that meets the convergence test (DESIGN.md section 6) and that each robot can drive to.
:func:`ring_layout_feasibility` searches for one: it takes ``ring_points`` evenly spaced
positions on the ring and keeps those

- clear of every capsule by the robot's radius plus ``obstacle_margin_m``,
- in sight of the target (the segment to it crosses no capsule), and
- reachable from the robot's start along the planner's grid (the free nodes of
  :func:`controllers.planning.build_fields`, joined by the search's moves);

then tries every set of N of them whose robots are ``mate_clearance_m`` apart (surface to
surface), assigning each robot a position it can reach, and keeps the layout of the best
covariance efficiency, as :func:`train.metrics.covariance_efficiency` computes it there. The
layout is feasible when that efficiency is at least ``min_efficiency``.

:func:`scenario_feasibility` runs it on the map and the starts that one reset seed draws.
"""

from __future__ import annotations

import itertools
import math
from dataclasses import dataclass, field

import numpy as np
from numpy.typing import NDArray

from controllers.planning import SEARCH_MOVES, PlannerConfig, build_fields
from envs.config import EnvConfig
from envs.geometry import capsule_clearance
from envs.scenario import Scenario
from envs.scenarios import resolve_scenario
from envs.sensing import NoiseModel
from envs.target_tracking_v3 import parallel_env
from envs.validation import require, require_integers
from train.metrics import covariance_efficiency

_SIGHT_STEP_M = 0.01
"""Spacing of the points a line of sight is tested at (m)."""
_ESCAPE_CELLS = 3
"""How far from a start (in cells) the free nodes it may drive to in a straight line lie."""


@dataclass(frozen=True, kw_only=True)
class FeasibilityConfig:
    """What a layout on the ring must satisfy, and how finely it is searched."""

    ring_points: int = 72
    """Candidate positions, evenly spaced round the ring."""
    obstacle_margin_m: float = 0.2
    """Least clearance from a robot's surface to a capsule at its position (m); the default is
    the cost's obstacle protection clearance, inside which the attraction is cut."""
    mate_clearance_m: float = 0.25
    """Least clearance between two robots' surfaces (m); the default is the cost's mate
    protection clearance."""
    min_efficiency: float = 0.95
    """Smallest covariance efficiency a feasible layout has (the convergence test's)."""
    max_layouts: int = 5_000_000
    """Largest number of position sets tried; more raises ``ValueError`` (lower ring_points)."""
    planner: PlannerConfig = field(default_factory=PlannerConfig)
    """The grid whose free nodes decide reachability."""

    def __post_init__(self) -> None:
        require_integers(self, ("ring_points", "max_layouts"), 1)
        for name in ("obstacle_margin_m", "mate_clearance_m"):
            require(self, name, lambda value: value >= 0, "a non-negative number")
        require(self, "min_efficiency", lambda value: 0.0 < value <= 1.0, "in (0, 1]")


@dataclass(frozen=True)
class RingFeasibility:
    """The answer of :func:`ring_layout_feasibility`."""

    feasible: bool
    """Some layout meets every condition and ``min_efficiency``."""
    best_efficiency: float
    """Best covariance efficiency of a layout meeting the other conditions (0 if none)."""
    layout_xy: NDArray[np.float64] | None
    """``(N, 2)`` that layout, row i robot i's position (m); None if there is none."""
    usable: NDArray[np.bool_]
    """``(N, ring_points)`` which ring positions each robot can use (clear, in sight, reached)."""
    ring_xy: NDArray[np.float64]
    """``(ring_points, 2)`` the candidate positions (m)."""
    reason: str | None
    """Why it is not feasible, in words; None when it is."""


def ring_positions(
    target_xy: NDArray[np.float64], desired_distance_m: float, ring_points: int
) -> NDArray[np.float64]:
    """``(ring_points, 2)`` positions evenly spaced on the ring, from bearing 0 (m)."""
    angle = 2.0 * np.pi * np.arange(ring_points) / ring_points
    return np.asarray(target_xy, dtype=np.float64) + desired_distance_m * np.stack(
        [np.cos(angle), np.sin(angle)], axis=1
    )


def _in_sight(
    points: NDArray[np.float64], target_xy: NDArray[np.float64], capsules: NDArray[np.float64]
) -> NDArray[np.bool_]:
    """Which points see the target: their segment to it touches no capsule."""
    out = np.zeros(len(points), dtype=np.bool_)
    for k, point in enumerate(points):
        samples = max(2, int(math.ceil(np.hypot(*(target_xy - point)) / _SIGHT_STEP_M)) + 1)
        t = np.linspace(0.0, 1.0, samples)[:, None]
        line = point + t * (target_xy - point)
        out[k] = bool(np.all(capsule_clearance(line, capsules, 0.0) > 0.0))
    return out


def _reachable(
    config: PlannerConfig,
    start_xy: NDArray[np.float64],
    target_xy: NDArray[np.float64],
    capsules: NDArray[np.float64],
    points: NDArray[np.float64],
    robot_radius_m: float,
    desired_distance_m: float,
) -> NDArray[np.bool_]:
    """Which points the robot at ``start_xy`` reaches over the planner's free nodes."""
    relative = capsules.copy()
    relative[:, 0:4] -= np.tile(start_xy, 2)
    fields = build_fields(
        config,
        (target_xy - start_xy)[None],
        relative[None],
        np.ones((1, len(capsules)), dtype=np.bool_),
        robot_radius_m=robot_radius_m,
        desired_distance_m=desired_distance_m,
        force=True,
    )
    free = fields.free[0]
    nx, ny = (int(v) for v in fields.shape[0])
    h = fields.resolution_m

    def node(xy: NDArray[np.float64]) -> tuple[int, int]:
        local = (xy - start_xy - fields.origin[0]) / h
        return int(round(float(local[0]))), int(round(float(local[1])))

    def inside(ix: int, iy: int) -> bool:
        return 0 <= ix < nx and 0 <= iy < ny and bool(free[iy, ix])

    reached = np.zeros((ny, nx), dtype=np.bool_)
    # A start nearer a capsule than the free nodes' clearance (a jittered start by a wall) is
    # left by the free nodes nearby that the robot reaches in a straight line without contact.
    sx, sy = node(start_xy)
    frontier: list[tuple[int, int]] = []
    for ox in range(-_ESCAPE_CELLS, _ESCAPE_CELLS + 1):
        for oy in range(-_ESCAPE_CELLS, _ESCAPE_CELLS + 1):
            ix, iy = sx + ox, sy + oy
            if inside(ix, iy):
                goal = start_xy + fields.origin[0] + h * np.array([ix, iy])
                t = np.linspace(0.0, 1.0, 2 * _ESCAPE_CELLS + 2)[:, None]
                line = start_xy + t * (goal - start_xy)
                if np.all(capsule_clearance(line, capsules, robot_radius_m) >= 0.0):
                    reached[iy, ix] = True
                    frontier.append((ix, iy))
    while frontier:
        ix, iy = frontier.pop()
        for ox, oy in SEARCH_MOVES:
            jx, jy = ix + int(ox), iy + int(oy)
            if inside(jx, jy) and not reached[jy, jx]:
                reached[jy, jx] = True
                frontier.append((jx, jy))
    out = np.zeros(len(points), dtype=np.bool_)
    for k, point in enumerate(points):
        ix, iy = node(point)
        out[k] = 0 <= ix < nx and 0 <= iy < ny and bool(reached[iy, ix])
    return out


def ring_layout_feasibility(
    robot_xy: NDArray[np.float64],
    target_xy: NDArray[np.float64],
    capsules: NDArray[np.float64],
    *,
    robot_radius_m: float,
    desired_distance_m: float,
    noise: NoiseModel,
    config: FeasibilityConfig | None = None,
) -> RingFeasibility:
    """Search the ring round ``target_xy`` for a layout of the team that meets the test.

    Args:
        robot_xy: ``(N, 2)`` the robots' starts (m).
        target_xy: ``(2,)`` the target (m).
        capsules: ``(K, 5)`` every obstacle (walls, discs, the field's boundary) as capsules.
        robot_radius_m: the robots' radius (m).
        desired_distance_m: D_val, the ring's radius (m).
        noise: the camera's noise model (what the efficiency is computed with).
        config: the conditions and the search's resolution.
    """
    config = FeasibilityConfig() if config is None else config
    robot_xy = np.asarray(robot_xy, dtype=np.float64).reshape(-1, 2)
    target_xy = np.asarray(target_xy, dtype=np.float64)
    capsules = np.asarray(capsules, dtype=np.float64).reshape(-1, 5)
    n = len(robot_xy)
    ring = ring_positions(target_xy, desired_distance_m, config.ring_points)
    clear = np.all(
        capsule_clearance(ring, capsules, robot_radius_m) >= config.obstacle_margin_m,
        axis=1,
    )
    sight = _in_sight(ring, target_xy, capsules)
    usable = np.zeros((n, len(ring)), dtype=np.bool_)
    candidates = np.flatnonzero(clear & sight)
    for i in range(n):
        usable[i, candidates] = _reachable(
            config.planner,
            robot_xy[i],
            target_xy,
            capsules,
            ring[candidates],
            robot_radius_m,
            desired_distance_m,
        )
    used = np.flatnonzero(usable.any(axis=0))

    def answer(
        best: float, layout: NDArray[np.float64] | None, reason: str | None
    ) -> RingFeasibility:
        return RingFeasibility(
            feasible=reason is None,
            best_efficiency=best,
            layout_xy=layout,
            usable=usable,
            ring_xy=ring,
            reason=reason,
        )

    if not np.all(usable.any(axis=1)):
        lost = [int(i) for i in np.flatnonzero(~usable.any(axis=1))]
        return answer(
            0.0, None, f"robots {lost} reach no clear ring position in sight of the target"
        )
    if math.comb(len(used), n) > config.max_layouts:
        raise ValueError(
            f"{math.comb(len(used), n)} position sets exceed FeasibilityConfig.max_layouts="
            f"{config.max_layouts}: lower FeasibilityConfig.ring_points"
        )
    gap = np.hypot(*(ring[used, None] - ring[None, used]).transpose(2, 0, 1)) - 2 * robot_radius_m
    apart = gap >= config.mate_clearance_m
    distance = np.full(n, desired_distance_m)
    best, best_layout = 0.0, None
    for chosen in itertools.combinations(range(len(used)), n):
        if not all(apart[a, b] for a, b in itertools.combinations(chosen, 2)):
            continue
        assignment = next(
            (
                order
                for order in itertools.permutations(used[list(chosen)])
                if all(usable[i, order[i]] for i in range(n))
            ),
            None,
        )
        if assignment is None:
            continue
        layout = ring[list(assignment)]
        bearing = np.arctan2(layout[:, 1] - target_xy[1], layout[:, 0] - target_xy[0])
        efficiency = covariance_efficiency(distance, bearing, noise)
        if efficiency > best:
            best, best_layout = efficiency, layout
    if best_layout is None:
        return answer(0.0, None, "no set of usable ring positions keeps the mates apart")
    if best < config.min_efficiency:
        return answer(
            best, best_layout, f"the best layout's efficiency {best:.3f} is below the test's"
        )
    return answer(best, best_layout, None)


def scenario_feasibility(
    scenario: Scenario | str,
    seed: int,
    env_config: EnvConfig | None = None,
    config: FeasibilityConfig | None = None,
) -> RingFeasibility:
    """:func:`ring_layout_feasibility` on the map and starts ``reset(seed=seed)`` draws."""
    env = parallel_env(scenario=resolve_scenario(scenario), config=env_config)
    env.reset(seed=seed)
    scene = env.snapshot()
    return ring_layout_feasibility(
        scene["robot_pose"][:, 0:2],
        scene["target_xy"],
        scene["capsules"],
        robot_radius_m=env.scenario.robot_radius_m,
        desired_distance_m=env.config.reward.cost.desired_distance_m,
        noise=env.config.sensor.noise,
        config=config,
    )
