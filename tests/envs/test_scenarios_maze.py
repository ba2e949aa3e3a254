"""The maze is solvable: every draw leaves the ball's cell room for a converged formation.

"Solvable" asks more than a path (``tests/controllers/test_planning.py`` checks that the
planner reaches the ring from every start): the two robots must be able to hold the
convergence test of DESIGN.md section 6 (each within the tolerance of D_val, covariance
efficiency >= 0.95) at clearances where the cost does not push them off, that is clear of every
wall by the obstacle term's reach D_O and of each other by D_M. A maze where no such formation
exists would be unsolvable for any controller that respects the cost, and the generator must
not draw it.
"""

from __future__ import annotations

import numpy as np
import pytest

from envs import get_scenario, target_tracking_v3
from envs.cost import CostParams
from envs.geometry import capsule_clearance
from train.metrics import ConvergenceCriteria


def _best_formation(
    capsules: np.ndarray,
    target: np.ndarray,
    cost: CostParams,
    criteria: ConvergenceCriteria,
    noise: object,
    robot_radius_m: float,
    radial_offsets_m: np.ndarray,
) -> float:
    """Largest covariance efficiency of two robots at ``D_val + radial_offsets_m`` from the
    target, clear of every capsule by D_O and of each other by D_M (0 when none fits)."""
    angles = np.radians(np.arange(0.0, 360.0, 1.0))
    distance = np.repeat(cost.desired_distance_m + radial_offsets_m, len(angles))
    bearing = np.tile(angles, len(radial_offsets_m))
    points = target + distance[:, None] * np.stack([np.cos(bearing), np.sin(bearing)], axis=-1)
    clear = capsule_clearance(points, capsules, robot_radius_m).min(axis=-1)
    keep = clear >= cost.obstacle_distance_m
    points, distance, bearing = points[keep], distance[keep], bearing[keep]
    if len(points) < 2:
        return 0.0
    first, second = np.triu_indices(len(points), 1)
    gap = np.hypot(*(points[first] - points[second]).T) - 2 * robot_radius_m
    pairs = gap >= cost.mate_distance_m
    first, second = first[pairs], second[pairs]
    if not len(first):
        return 0.0
    # DESIGN.md section 6: efficiency = 1 - |A|^2 / (T / 2)^2 for two robots, A = 0 possible.
    radial, tangential = noise.std(distance)  # type: ignore[attr-defined]
    along, across = 1.0 / radial**2, 1.0 / tangential**2
    half_total = 0.5 * (along + across)[first] + 0.5 * (along + across)[second]
    amplitude = 0.5 * np.abs(along - across)
    resultant = np.abs(
        amplitude[first] * np.exp(2j * bearing[first])
        + amplitude[second] * np.exp(2j * bearing[second])
    )
    smallest = np.abs(amplitude[first] - amplitude[second])
    efficiency = (half_total**2 - resultant**2) / (half_total**2 - smallest**2)
    return float(efficiency.max())


def _maze(seed: int) -> tuple[np.ndarray, np.ndarray, object]:
    env = target_tracking_v3.parallel_env(scenario=get_scenario("maze", start_jitter_m=0.3))
    env.reset(seed=seed)
    capsules = np.concatenate(
        [env.scenario.static_capsules(), *[w.capsules() for w in env.random_discs]]
    )
    return capsules, np.asarray(env.scenario.target_start), env


@pytest.mark.parametrize("seed", [*range(10), *range(500_000_000, 500_000_010)])
def test_every_maze_holds_a_converged_formation_clear_of_the_cost(seed: int) -> None:
    capsules, target, env = _maze(seed)
    cost, criteria = CostParams(), ConvergenceCriteria()
    tolerance = criteria.distance_tolerance_m
    best = _best_formation(
        capsules,
        target,
        cost,
        criteria,
        env.config.sensor.noise,
        env.scenario.robot_radius_m,
        np.linspace(-tolerance, tolerance, 13),
    )
    assert best >= criteria.min_efficiency


def test_the_check_refuses_a_cell_too_small_for_the_formation() -> None:
    """The check can fail: in a closed 2 m x 2 m box round the ball no formation is clear of
    D_O, and even in the maze's own cells the ring itself (no distance tolerance) often is not."""
    capsules, target, env = _maze(0)
    cost, criteria = CostParams(), ConvergenceCriteria()
    half = 1.0
    box = np.array(
        [
            [target[0] - half, target[1] - half, target[0] + half, target[1] - half, 0.05],
            [target[0] + half, target[1] - half, target[0] + half, target[1] + half, 0.05],
            [target[0] + half, target[1] + half, target[0] - half, target[1] + half, 0.05],
            [target[0] - half, target[1] + half, target[0] - half, target[1] - half, 0.05],
        ]
    )
    tolerance = criteria.distance_tolerance_m
    noise, radius = env.config.sensor.noise, env.scenario.robot_radius_m
    offsets = np.linspace(-tolerance, tolerance, 13)
    assert _best_formation(box, target, cost, criteria, noise, radius, offsets) == 0.0
    on_ring = [
        _best_formation(*_maze(seed)[:2], cost, criteria, noise, radius, np.zeros(1))
        for seed in range(10)
    ]
    assert min(on_ring) < criteria.min_efficiency
