"""Shared helpers of the controllers tests: hand-built observations through the layout."""

from __future__ import annotations

from collections.abc import Callable, Sequence
from typing import Any

import numpy as np
import pytest
from numpy.typing import NDArray

from envs.geometry import capsule_clearance
from envs.layout import ObservationLayout

ObservationBuilder = Callable[..., NDArray[np.float32]]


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
