"""The planner's distance field against a brute-force fine-grid Dijkstra, and its guarantees."""

from __future__ import annotations

import heapq
import math

import numpy as np
import pytest

from controllers.planning import PlannerConfig
from envs.geometry import capsule_clearance
from tests.controllers.conftest import D_VAL_M, ROBOT_RADIUS_M, planner_fields, random_obstacles


def _random_map(rng: np.random.Generator) -> tuple[np.ndarray, np.ndarray]:
    """A target and 3-6 walls or discs round the robot at the origin, in a 6 m box, and a wall
    across the middle of the straight way from the robot to the target."""
    while True:
        target, caps = _random_obstacles(rng)
        middle = target / 2
        across = np.array([-target[1], target[0]]) / np.hypot(*target)
        half = rng.uniform(0.6, 1.4)
        wall = [*(middle - half * across), *(middle + half * across), 0.05]
        caps = np.concatenate([caps, [wall]])
        clear = capsule_clearance(np.stack([np.zeros(2), target]), caps, 0.0).min(axis=-1)
        if np.hypot(*target) > 1.5 and clear[0] > 0.5 and clear[1] > 0.11:
            return target, caps


def _random_obstacles(rng: np.random.Generator) -> tuple[np.ndarray, np.ndarray]:
    caps = np.array(random_obstacles(rng, rng.integers(3, 7), 2.5, (0.8, 2.5)))
    while True:
        target = rng.uniform(-2.3, 2.3, 2)
        if np.all(capsule_clearance(target, caps, 0.11) > 0):
            return target, caps


_BOX = np.array(
    [
        [-2.9, -2.9, 2.9, -2.9, 0.05],
        [2.9, -2.9, 2.9, 2.9, 0.05],
        [2.9, 2.9, -2.9, 2.9, 0.05],
        [-2.9, 2.9, -2.9, -2.9, 0.05],
    ]
)


def _segment_hits(p: np.ndarray, q: np.ndarray, caps: np.ndarray, radius: float = 0.0) -> bool:
    """Whether a disc of ``radius`` swept from ``p`` to ``q`` overlaps a capsule."""
    samples = p + np.linspace(0.0, 1.0, 200)[:, None] * (q - p)
    return bool(np.any(capsule_clearance(samples, caps, radius) < 0.0))


def _is_goal(
    target: np.ndarray, point: np.ndarray, caps: np.ndarray, way_clearance_m: float | None
) -> bool:
    """In sight of the target; with ``way_clearance_m``, beyond the ring the robot's disc also
    keeps that clearance along the straight way to it."""
    if _segment_hits(target, point, caps):
        return False
    d = float(np.hypot(*(point - target)))
    if way_clearance_m is None or d <= D_VAL_M:
        return True
    ring = target + D_VAL_M * (point - target) / d
    return not _segment_hits(ring, point, caps, ROBOT_RADIUS_M + way_clearance_m)


def _reference(
    target: np.ndarray,
    caps: np.ndarray,
    blocked_below: float,
    fine: float,
    half: float,
    way_clearance_m: float | None = None,
) -> tuple[np.ndarray, np.ndarray]:
    """Brute force: 16-connected Dijkstra on a grid of spacing ``fine`` over ``[-half, half]^2``
    from every free goal node (:func:`_is_goal`, exact segment tests), valued |D_val - d|."""
    axis = np.arange(-half, half + 1e-9, fine)
    xx, yy = np.meshgrid(axis, axis)
    nodes = np.stack([xx, yy], axis=-1)
    free = capsule_clearance(nodes, caps, ROBOT_RADIUS_M).min(axis=-1) >= blocked_below
    dist = np.full(xx.shape, np.inf)
    heap: list[tuple[float, int, int]] = []
    for iy, ix in zip(*np.nonzero(free), strict=True):
        point = nodes[iy, ix]
        if _is_goal(target, point, caps, way_clearance_m):
            dist[iy, ix] = abs(D_VAL_M - float(np.hypot(*(point - target))))
            heap.append((dist[iy, ix], iy, ix))
    heapq.heapify(heap)
    moves = [
        (dy, dx)
        for dy in range(-2, 3)
        for dx in range(-2, 3)
        if (dx or dy) and math.gcd(abs(dx), abs(dy)) == 1
    ]
    while heap:
        d, iy, ix = heapq.heappop(heap)
        if d > dist[iy, ix]:
            continue
        for dy, dx in moves:
            jy, jx = iy + dy, ix + dx
            if 0 <= jy < free.shape[0] and 0 <= jx < free.shape[1] and free[jy, jx]:
                step = fine * math.hypot(dx, dy)
                if d + step < dist[jy, jx]:
                    dist[jy, jx] = d + step
                    heapq.heappush(heap, (d + step, jy, jx))
    return axis, dist


@pytest.mark.parametrize(
    ("seed", "way_clearance_m"), [(0, None), (1, None), (2, None), (3, None), (0, 0.2), (1, 0.2)]
)
def test_field_matches_a_fine_grid_dijkstra(seed: int, way_clearance_m: float | None) -> None:
    """Between two brute-force references on a grid four times finer: one with the planner's
    clearance (a lower bound: it also passes gaps narrower than a coarse cell), one with a cell
    more (an upper bound: every gap it passes holds a coarse node)."""
    rng = np.random.default_rng(seed)
    target, caps = _random_map(rng)
    # Closed by walls, as the field is, so that both grids cover the whole free space.
    caps = np.concatenate([caps, _BOX])
    config = PlannerConfig(
        margin_m=0.0,
        penalty=1.0,
        box_margin_m=3.5,
        max_extent_m=8.0,
        way_clearance_m=way_clearance_m,
    )
    h = config.resolution_m
    fine = h / 4
    _, loose = _reference(target, caps, 1.12 * h, fine, 3.0, way_clearance_m)
    _, tight = _reference(target, caps, 1.12 * h + h, fine, 3.0, way_clearance_m)
    fields = planner_fields(config, target[None], caps[None], force=True)
    candidates = rng.uniform(-2.4, 2.4, (400, 2))
    clear = capsule_clearance(candidates, caps, ROBOT_RADIUS_M).min(axis=-1) > 1.12 * h + 2 * h
    index = np.rint((candidates + 3.0) / fine).astype(int)
    lower = loose[index[:, 1], index[:, 0]]
    upper = tight[index[:, 1], index[:, 0]]
    got = fields.value(candidates[None])[0]
    reached = fields.status_names()[0] == "ok"
    robot = int(round(3.0 / fine))
    # Where the robot's way to the ring needs a gap of about one cell, either answer is right.
    if np.isfinite(tight[robot, robot]):
        assert reached
    if not np.isfinite(loose[robot, robot]):
        assert fields.status_names()[0] == "unreachable"
    if not reached:
        return
    compared = clear & np.isfinite(upper)
    assert compared.sum() > 100
    # The grid's resolution: a cell, plus the 2.7% a 16-connected search allows off its axes.
    tolerance = h + 0.03 * upper[compared]
    assert np.all(got[compared] >= lower[compared] - tolerance)
    assert np.all(got[compared] <= upper[compared] + tolerance)


def test_the_straight_distance_where_nothing_hides_the_target() -> None:
    config = PlannerConfig()
    target = np.array([[2.0, 0.5]])
    caps = np.array([[[-3.0, -3.0, -3.0, 3.0, 0.05]]])
    fields = planner_fields(config, target, caps)
    assert fields.status_names() == ("straight",)
    points = np.array([[[0.0, 0.0], [1.0, 0.2], [-0.5, 1.0]]])
    straight = np.abs(1.0 - np.hypot(*(target[:, None] - points).transpose(2, 0, 1)))
    np.testing.assert_array_equal(fields.value(points), straight)


def test_the_field_leads_round_a_wall() -> None:
    """Behind a wall the field is the way to where the target comes into sight, then to the
    ring: longer than the straight term, shorter than the way through the wall's end."""
    target = np.array([[-2.0, 0.0]])
    caps = np.array([[[-1.0, -1.5, -1.0, 1.0, 0.05]]])
    fields = planner_fields(PlannerConfig(margin_m=0.0, penalty=1.0), target, caps)
    assert fields.status_names() == ("ok",)
    value = float(fields.value(np.zeros((1, 1, 2)))[0, 0])
    # Nodes are free from a clearance of 1.12 h = 0.112 m.
    corner = np.array([-1.0, 1.0 + 0.05 + 0.25 + 0.112])
    through_the_end = np.hypot(*corner) + np.hypot(*(target[0] - corner)) - 1.0
    # The target comes into sight beyond the line from it past the wall's upper end, the
    # nearer one from the robot.
    end = np.array([-1.0, 1.05])
    toward = (end - target[0]) / np.hypot(*(end - target[0]))
    to_sight = abs(float(target[0, 0] * toward[1] - target[0, 1] * toward[0]))
    # Within the tolerance of the Dijkstra comparison above: first-order fast marching is
    # least accurate next to a corner, where the front is not smooth.
    assert to_sight < value < through_the_end + 2 * 0.1 + 0.03 * through_the_end
    gradient = fields.gradient(np.zeros((1, 2)))[0]
    assert gradient[1] < 0  # downhill is upwards, round the nearer end


def test_an_enclosed_target_is_unreachable_not_a_hang() -> None:
    box = [
        (-3.0, -1.0, -1.0, -1.0),
        (-1.0, -1.0, -1.0, 1.0),
        (-1.0, 1.0, -3.0, 1.0),
        (-3.0, 1.0, -3.0, -1.0),
    ]
    caps = np.array([[[*segment, 0.05] for segment in box]])
    target = np.array([[-2.0, 0.0]])
    # No wall-clock bound (it would count numba's compile and the machine's load): the search
    # must return at all, with the status, where a search that does not stop at an enclosed
    # goal would never return.
    fields = planner_fields(PlannerConfig(), target, caps)
    assert fields.status_names() == ("unreachable",)
    # The caller falls back to the straight distance.
    assert fields.value(np.zeros((1, 1, 2)))[0, 0] == pytest.approx(abs(1.0 - 2.0))
    assert len(fields.path(np.zeros(2))) == 0


def test_a_target_inside_an_obstacle_has_no_goal() -> None:
    caps = np.array([[[1.5, 0.0, 1.5, 0.0, 0.5]]])
    fields = planner_fields(PlannerConfig(), np.array([[1.5, 0.0]]), caps)
    assert fields.status_names() == ("no_goal",)


@pytest.mark.parametrize("seed", range(12))
def test_a_path_never_comes_closer_than_the_robot_radius(seed: int) -> None:
    rng = np.random.default_rng(100 + seed)
    target, caps = _random_map(rng)
    config = PlannerConfig(box_margin_m=3.5, max_extent_m=8.0)
    h = config.resolution_m
    fields = planner_fields(config, target[None], caps[None], force=True)
    starts = rng.uniform(-2.5, 2.5, (400, 2))
    starts = starts[capsule_clearance(starts, caps, ROBOT_RADIUS_M).min(axis=-1) > h]
    # Starts the target is hidden from, where a path has somewhere to go.
    starts = [np.zeros(2)] + [s for s in starts if _segment_hits(target, s, caps)][:30]
    walked = 0
    for start in starts:
        path = fields.path(start)
        if len(path) < 2:
            continue
        walked += 1
        dense = (
            path[:-1, None] + np.linspace(0, 1, 20)[None, :, None] * np.diff(path, axis=0)[:, None]
        ).reshape(-1, 2)
        assert capsule_clearance(dense, caps, ROBOT_RADIUS_M).min() >= 0.0
        # It ends where the target is in sight.
        assert not _segment_hits(target, path[-1], caps)
    assert walked > 0


def test_a_way_grazing_a_jamb_is_no_goal_with_a_way_clearance() -> None:
    """Through a door 1.1 m wide, the target is in sight from next to a jamb, but the disc's
    straight way there passes the jamb closer than 0.2 m: with ``way_clearance_m`` the field
    leads on to the door's axis, where the term is the straight one."""
    jambs = np.array([[[-1.0, -3.0, -1.0, -0.55, 0.05], [-1.0, 0.55, -1.0, 3.0, 0.05]]])
    target = np.array([[-3.0, 0.0]])
    # On the door's axis, and 0.35 m off it, level with the jamb's end.
    points = np.array([[[0.0, 0.0], [-0.6, 0.35]]])
    straight = np.abs(1.0 - np.hypot(*(target[:, None] - points).transpose(2, 0, 1)))
    values = {}
    for way in (None, 0.2):
        fields = planner_fields(PlannerConfig(way_clearance_m=way), target, jambs, force=True)
        assert fields.status_names() == ("ok",)
        values[way] = fields.value(points)[0]
    np.testing.assert_allclose(values[None], straight[0], atol=1e-12)
    assert values[0.2][0] == pytest.approx(straight[0, 0], abs=1e-12)
    assert values[0.2][1] > straight[0, 1] + 0.05


def test_planner_config_names_the_bad_field() -> None:
    with pytest.raises(ValueError, match="PlannerConfig.resolution_m"):
        PlannerConfig(resolution_m=0.0)
    with pytest.raises(ValueError, match="PlannerConfig.penalty"):
        PlannerConfig(penalty=0.5)
    with pytest.raises(ValueError, match="PlannerConfig.max_extent_m"):
        PlannerConfig(max_extent_m=0.2)
    with pytest.raises(ValueError, match="PlannerConfig.way_clearance_m"):
        PlannerConfig(way_clearance_m=-0.1)


@pytest.mark.parametrize(
    ("reach", "force"),
    [(-math.inf, True), (math.inf, True), (math.inf, False), (math.nan, False), (-0.1, True)]
    + [(np.array([0.1, 0.2]), False)],
)
def test_build_fields_refuses_a_bad_reach_by_name(reach: object, force: bool) -> None:
    with pytest.raises(ValueError, match="reach_m"):
        planner_fields(
            PlannerConfig(),
            np.array([[2.0, 0.5]]),
            np.array([[[1.0, -1.0, 1.0, 1.0, 0.05]]]),
            reach_m=np.atleast_1d(np.asarray(reach, dtype=np.float64)),
            force=force,
        )


def test_a_row_without_reach_gets_no_field() -> None:
    # -inf is how the predictor marks a robot with no target: never built, even where a wall
    # hides the target.
    fields = planner_fields(
        PlannerConfig(),
        np.array([[2.0, 0.5], [2.0, 0.5]]),
        np.array([[[1.0, -1.0, 1.0, 1.0, 0.05]]] * 2),
        reach_m=np.array([-math.inf, 0.3]),
    )
    assert fields.status_names() == ("straight", "ok")


@pytest.mark.parametrize("seed", range(10))
def test_every_maze_is_solvable_for_the_planner(seed: int) -> None:
    """From every robot's start, with the whole maze known, the ring is reachable."""
    from envs import get_scenario, target_tracking_v3

    env = target_tracking_v3.parallel_env(scenario=get_scenario("maze", start_jitter_m=0.3))
    env.reset(seed=seed)
    capsules = np.concatenate(
        [env.scenario.static_capsules(), *[w.capsules() for w in env.random_discs]]
    )
    assert len(env.random_discs) >= 7  # a wall or two on every interior edge
    starts = env.world.robot_pose[:, :2].copy()
    target = np.asarray(env.scenario.target_start)
    for start in starts:
        relative = capsules.copy()
        relative[:, 0:4] -= np.tile(start, 2)
        fields = planner_fields(PlannerConfig(), (target - start)[None], relative[None], force=True)
        assert fields.status_names() == ("ok",)
        assert len(fields.path(np.zeros(2))) >= 1  # ends where the ball is in sight


def test_the_fast_atan2_keeps_its_error_bound() -> None:
    from controllers.planning import _ATAN_ERROR_RAD, _fast_atan2

    rng = np.random.default_rng(0)
    angles = np.concatenate([rng.uniform(-math.pi, math.pi, 20000), np.arange(-8, 9) * math.pi / 8])
    radii = rng.uniform(1e-3, 10.0, angles.shape)
    for x, y in zip(radii * np.cos(angles), radii * np.sin(angles), strict=True):
        assert abs(_fast_atan2(y, x) - math.atan2(y, x)) < _ATAN_ERROR_RAD / 10


def test_sight_bins_match_the_exact_formula_bit_for_bit() -> None:
    """On grids whose nodes fall on bin edges (rows and columns through the target, diagonals)
    and off them: every bin the fast path decides is the atan2 formula's; the rest are left to
    the exact one."""
    from controllers.planning import _PAD, _UNDECIDED, _exact_sight_bin, _sight_bins

    n_bins, h, nx, ny = 720, 0.1, 41, 37
    rng = np.random.default_rng(1)
    decided = 0
    for target in [(0.0, 0.0), (0.3, -0.7), *rng.uniform(-2.0, 2.0, (6, 2))]:
        tx, ty = float(target[0]), float(target[1])
        ox, oy = -2.0, -1.8
        stride = nx + 2 * _PAD
        distance = np.empty((ny + 2 * _PAD) * stride)
        bins = np.empty((ny + 2 * _PAD) * stride, dtype=np.int64)
        _sight_bins(ox, oy, nx, ny, h, tx, ty, n_bins, distance, bins)
        for iy in range(ny):
            for ix in range(nx):
                dx, dy = ox + ix * h - tx, oy + iy * h - ty
                exact = min(
                    max(int((math.atan2(dy, dx) + math.pi) * (n_bins / (2.0 * math.pi))), 0),
                    n_bins - 1,
                )
                p = (iy + _PAD) * stride + ix + _PAD
                assert _exact_sight_bin(dx, dy, n_bins) == exact
                assert distance[p] == math.sqrt(dx * dx + dy * dy)
                if bins[p] != _UNDECIDED:
                    assert bins[p] == exact
                    decided += 1
    assert decided > 0.9 * 8 * nx * ny


def test_capsule_clearances_are_exact_within_the_band() -> None:
    """Every node of the box within the band of a capsule's surface gets its clearance (slanted,
    nearly axis-aligned, axis-aligned and zero-length capsules); nodes outside the box keep
    their value, and any node given a value gets the exact one."""
    from controllers.planning import _capsule_clearances
    from envs.geometry import point_capsule_clearance

    rng = np.random.default_rng(2)
    h, nx, ny, ox, oy, robot_radius, band = 0.1, 43, 39, -2.1, -1.9, 0.2, 0.35
    directions = [*rng.uniform(-math.pi, math.pi, 40), 0.0, 0.5 * math.pi, 1e-13, math.pi - 1e-9]
    skipped = 0
    for angle in directions:
        for length in (0.0, float(rng.uniform(0.05, 4.0))):
            ax, ay = rng.uniform(-2.5, 2.5, 2)
            capsule = np.array(
                [ax, ay, ax + length * math.cos(angle), ay + length * math.sin(angle), 0.1]
            )
            x0, x1 = sorted(int(v) for v in rng.integers(0, nx, 2))
            y0, y1 = sorted(int(v) for v in rng.integers(0, ny, 2))
            clearance = np.full(nx * ny, np.inf)
            _capsule_clearances(
                capsule, robot_radius, band, ox, oy, h, nx, x0, x1, y0, y1, clearance
            )
            for iy in range(ny):
                for ix in range(nx):
                    got = clearance[iy * nx + ix]
                    if not (x0 <= ix <= x1 and y0 <= iy <= y1):
                        assert got == np.inf
                        continue
                    exact = point_capsule_clearance(ox + ix * h, oy + iy * h, capsule, robot_radius)
                    if exact + robot_radius <= band:
                        assert got == pytest.approx(exact, abs=1e-12)
                    elif got == np.inf:
                        skipped += 1
                    else:
                        assert got == pytest.approx(exact, abs=1e-12)
    assert skipped > 0


def test_the_field_is_continuous_where_a_cell_is_partly_out_of_sight() -> None:
    """Across the edges of the cells that the wall's end hides in part, the distance term does
    not jump: their corners in sight hold the straight term at the point, as the cells wholly in
    sight do, not its value at their nodes."""
    target = np.array([[-2.0, 0.0]])
    wall = np.array([-1.0, -1.5, -1.0, 1.0, 0.05])
    fields = planner_fields(PlannerConfig(), target, wall[None, None])
    assert fields.status_names() == ("ok",)
    h, origin, sees = fields.resolution_m, fields.origin[0], fields.sees_target[0]
    rng = np.random.default_rng(5)
    # Points round the line of sight past the wall's end, each moved onto the nearest vertical
    # cell edge, then read a hair to either side of it.
    end = np.array([-1.0, 1.05])
    along = rng.uniform(0.3, 2.5, 400)[:, None] * (end - target[0]) / np.hypot(*(end - target[0]))
    points = end + along + rng.normal(0.0, 0.15, (400, 2))
    points[:, 0] = origin[0] + np.round((points[:, 0] - origin[0]) / h) * h
    step = np.array([1e-9, 0.0])
    left = fields.value((points - step)[None])[0]
    right = fields.value((points + step)[None])[0]
    mixed = 0
    for point in points:
        ix, iy = (int(v) for v in np.floor((point - origin) / h))
        for cell in (sees[iy : iy + 2, ix - 1 : ix + 1], sees[iy : iy + 2, ix : ix + 2]):
            mixed += bool(cell.any() and not cell.all())
    assert mixed >= 20
    finite = np.isfinite(left) & np.isfinite(right)
    np.testing.assert_allclose(left[finite], right[finite], atol=1e-6)
