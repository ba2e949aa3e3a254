"""Shared helpers of the controllers tests: hand-built observations through the layout, and the
planner tests' robot and random maps."""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from typing import Any

import numpy as np
import pytest
from numpy.typing import NDArray

from controllers.planning import DistanceFields, PlannerConfig, build_fields
from envs.geometry import capsule_clearance
from envs.layout import ObservationLayout

ObservationBuilder = Callable[..., NDArray[np.float32]]
ROBOT_RADIUS_M = 0.25
"""The planner tests' robot radius (m)."""
D_VAL_M = 1.0
"""The planner tests' ring radius, D_val (m)."""


@pytest.fixture
def layout() -> ObservationLayout:
    """A small layout: three mate slots and four obstacle slots, so padding is exercised."""
    return ObservationLayout(max_team_size=4, max_obstacles=4)


def build_observation(
    layout: ObservationLayout,
    *,
    position: Sequence[float] = (0.0, 0.0),
    heading: float = 0.0,
    velocity: Sequence[float] = (0.0, 0.0, 0.0),
    last_action: Sequence[float] = (0.0, 0.0, 0.0),
    target: Sequence[float] | None = (2.0, 0.0),
    target_velocity: Sequence[float] = (0.0, 0.0),
    mates: Sequence[Sequence[float]] = (),
    mate_velocities: Sequence[Sequence[float]] | None = None,
    mate_ages: Sequence[float] | None = None,
    capsules: Sequence[Sequence[float]] = (),
    robot_radius_m: float = 0.25,
) -> NDArray[np.float32]:
    """One robot's observation; every position is in the world frame (m).

    Args:
        layout: the layout to pack into.
        position: the robot's world position.
        heading: the robot's heading (rad).
        velocity: world ``vx, vy`` (m/s) and ``omega`` (rad/s).
        last_action: the normalised action applied last step.
        target: the target's world position, or ``None`` for no track.
        target_velocity: the target's world velocity (m/s).
        mates: mates' world positions.
        mate_velocities: mates' world velocities (default zero).
        mate_ages: ages of the mates' RTDB entries (s, default zero).
        capsules: obstacle capsules ``(ax, ay, bx, by, radius)`` in the world frame.
        robot_radius_m: for ordering the obstacle slots nearest first, as the env does.
    """
    here = np.asarray(position, dtype=np.float64)
    m, k = layout.n_mates, layout.max_obstacles
    fields: dict[str, Any] = {
        "self_position": here,
        "self_heading": [np.cos(heading), np.sin(heading)],
        "self_velocity": velocity,
        "last_action": last_action,
    }
    mate_position = np.zeros((m, 2))
    mate_velocity = np.zeros((m, 2))
    mate_age = np.zeros(m)
    n = len(mates)
    if n:
        mate_position[:n] = np.asarray(mates, dtype=np.float64) - here
        if mate_velocities is not None:
            mate_velocity[:n] = mate_velocities
        if mate_ages is not None:
            mate_age[:n] = mate_ages
    fields.update(
        mate_mask=np.arange(m) < n,
        mate_position=mate_position,
        mate_velocity=mate_velocity,
        mate_heading=np.tile([1.0, 0.0], (m, 1)),
        mate_age=mate_age,
    )
    if target is not None:
        fields.update(
            target_known=[1.0],
            target_position=np.asarray(target, dtype=np.float64) - here,
            target_velocity=target_velocity,
            target_covariance=[1e-4, 0.0, 1e-4],
            target_visible=[1.0],
        )
    slots = np.zeros((k, 5))
    if len(capsules):
        world = np.asarray(capsules, dtype=np.float64)
        nearest = np.argsort(capsule_clearance(here, world, robot_radius_m))[:k]
        relative = world[nearest].copy()
        relative[:, 0:2] -= here
        relative[:, 2:4] -= here
        slots[: len(nearest)] = relative
    fields.update(obstacle_mask=np.arange(k) < min(len(capsules), k), obstacle_capsule=slots)
    out = np.zeros(layout.size, dtype=np.float32)
    layout.pack(fields, out)
    return out


@pytest.fixture
def make_observation(layout: ObservationLayout) -> ObservationBuilder:
    """``make_observation(**kwargs)``: :func:`build_observation` on the small layout."""

    def make(**kwargs: Any) -> NDArray[np.float32]:
        return build_observation(layout, **kwargs)

    return make


@pytest.fixture
def random_observations(layout: ObservationLayout) -> Callable[[int, int], NDArray[np.float32]]:
    """``random_observations(count, seed)``: varied valid states, ``(count, size)``."""

    def make(count: int, seed: int) -> NDArray[np.float32]:
        rng = np.random.default_rng(seed)
        rows = []
        for _ in range(count):
            n_mates = int(rng.integers(0, layout.n_mates + 1))
            mates = [
                rng.uniform(0.7, 2.5) * np.array([np.cos(a), np.sin(a)])
                for a in rng.uniform(-np.pi, np.pi, n_mates)
            ]
            walls = [(x, -1.0, x, 1.0, 0.05) for x in rng.uniform(0.6, 2.0, rng.integers(0, 3))]
            rows.append(
                build_observation(
                    layout,
                    heading=float(rng.uniform(-np.pi, np.pi)),
                    velocity=(*rng.normal(0.0, 0.3, 2), float(rng.normal(0.0, 0.5))),
                    last_action=rng.uniform(-0.3, 0.3, 3),
                    target=rng.uniform(-3.0, 3.0, 2),
                    target_velocity=rng.normal(0.0, 0.3, 2),
                    mates=mates,
                    mate_velocities=rng.normal(0.0, 0.2, (n_mates, 2)),
                    capsules=walls,
                )
            )
        return np.stack(rows)

    return make


def random_obstacles(
    rng: np.random.Generator, count: int, spread_m: float, length_m: tuple[float, float]
) -> list[list[float]]:
    """``count`` random capsules ``[ax, ay, bx, by, radius]`` round the origin, for the planner's
    maps: seven in ten walls 0.05 m thick and ``length_m`` (low, high) long at a random angle,
    the rest discs of 0.1 to 0.4 m; each first end uniform in ``[-spread_m, spread_m]`` along
    each axis (m)."""
    capsules = []
    for _ in range(count):
        a = rng.uniform(-spread_m, spread_m, 2)
        if rng.random() < 0.7:
            angle = rng.uniform(0, math.pi)
            b = a + rng.uniform(*length_m) * np.array([math.cos(angle), math.sin(angle)])
            capsules.append([*a, *b, 0.05])
        else:
            capsules.append([*a, *a, rng.uniform(0.1, 0.4)])
    return capsules


def planner_fields(
    config: PlannerConfig, target: NDArray[Any], capsules: NDArray[Any], **options: Any
) -> DistanceFields:
    """:func:`build_fields` for the planner tests' robot (:data:`ROBOT_RADIUS_M`,
    :data:`D_VAL_M`) on every capsule of ``capsules`` ``(B, K, 5)`` and, where ``options``
    give ``mates_xy``, every mate; ``options`` are its other keywords."""
    if "mates_xy" in options:
        options.setdefault("mate_mask", np.ones(options["mates_xy"].shape[:2], dtype=bool))
    mask = np.ones(capsules.shape[:2], dtype=bool)
    return build_fields(
        config,
        target,
        capsules,
        mask,
        robot_radius_m=ROBOT_RADIUS_M,
        desired_distance_m=D_VAL_M,
        **options,
    )
