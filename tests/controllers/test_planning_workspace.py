"""The planner's work arrays are reused across calls: no call may see what another left there."""

from __future__ import annotations

import threading

import numpy as np

from controllers.planning import DistanceFields, PlannerConfig
from tests.controllers.conftest import planner_fields, random_obstacles


def _scenes(count: int, seed: int) -> list[dict[str, np.ndarray]]:
    """Random maps round the robot at the origin: walls and discs, a wall across the way to
    the target in most, some mates parked near the way, and reaches from none to the whole."""
    rng = np.random.default_rng(seed)
    scenes = []
    for _ in range(count):
        target = rng.uniform(-3.5, 3.5, 2)
        capsules = random_obstacles(rng, rng.integers(1, 7), 3.0, (0.5, 3.0))
        if rng.random() < 0.8:
            across = np.array([-target[1], target[0]]) / max(float(np.hypot(*target)), 1e-9)
            half = rng.uniform(0.5, 2.5)
            capsules.append([*(target / 2 - half * across), *(target / 2 + half * across), 0.05])
        mates = rng.uniform(-3.0, 3.0, (rng.integers(0, 4), 2))
        scenes.append(
            {
                "target": target[None],
                "capsules": np.array(capsules)[None],
                "reach": np.array([rng.choice([0.0, 0.3, 0.6, 2.0])]),
                "mates": mates[None],
                "velocity": rng.uniform(-0.4, 0.4, mates.shape)[None],
            }
        )
    return scenes


def _fields(scene: dict[str, np.ndarray], config: PlannerConfig) -> DistanceFields:
    return planner_fields(
        config,
        scene["target"],
        scene["capsules"],
        reach_m=scene["reach"],
        mates_xy=scene["mates"],
        mates_velocity=scene["velocity"],
    )


def _arrays(fields: DistanceFields) -> list[np.ndarray]:
    return [
        fields.values,
        fields.sees_target,
        fields.free,
        fields.origin,
        fields.shape,
        fields.status,
    ]


def _assert_same(first: DistanceFields, second: DistanceFields) -> None:
    for a, b in zip(_arrays(first), _arrays(second), strict=True):
        assert a.shape == b.shape
        assert a.dtype == b.dtype
        assert np.array_equal(a, b)


def test_fields_do_not_depend_on_the_calls_before() -> None:
    """Each map's fields bit for bit the same whichever maps were built before it, on two grid
    sizes (each its own work arrays) taken in turn."""
    scenes = _scenes(40, seed=3)
    configs = (PlannerConfig(), PlannerConfig(resolution_m=0.15, max_extent_m=8.0))
    forward = [[_fields(scene, config) for config in configs] for scene in scenes]
    backward = [[_fields(scene, config) for config in configs] for scene in scenes[::-1]][::-1]
    statuses = {int(f.status[0]) for row in forward for f in row}
    assert {0, 1} <= statuses  # straight rows and built fields both taken
    for ours, theirs in zip(forward, backward, strict=True):
        for first, second in zip(ours, theirs, strict=True):
            _assert_same(first, second)


def test_returned_fields_are_not_overwritten_by_the_next_call() -> None:
    scenes = [s for s in _scenes(40, seed=4) if _fields(s, PlannerConfig()).status[0] != 0]
    assert len(scenes) >= 2
    kept = _fields(scenes[0], PlannerConfig())
    copies = [a.copy() for a in _arrays(kept)]
    for scene in scenes[1:]:
        _fields(scene, PlannerConfig())
    for array, copy in zip(_arrays(kept), copies, strict=True):
        assert np.array_equal(array, copy)


def test_threads_build_the_fields_one_thread_builds() -> None:
    scenes = _scenes(12, seed=5)
    serial = [_fields(scene, PlannerConfig()) for scene in scenes]
    results: dict[int, list[DistanceFields]] = {}

    def work(index: int) -> None:
        order = scenes if index % 2 == 0 else scenes[::-1]
        built = [_fields(scene, PlannerConfig()) for scene in order]
        results[index] = built if index % 2 == 0 else built[::-1]

    threads = [threading.Thread(target=work, args=(i,)) for i in range(2)]
    for thread in threads:
        thread.start()
    for thread in threads:
        thread.join()
    for built in results.values():
        for first, second in zip(serial, built, strict=True):
            _assert_same(first, second)
