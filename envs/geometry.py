"""Vectorised planar geometry shared by the world, the sensors and the cost.

Every obstacle is described to controllers as a *capsule*: the set of points within
``radius`` of the segment ``a-b``. A disc is a capsule with ``a == b``; a wall of thickness
``t`` is a capsule of radius ``t / 2``; a convex polygon is the union of its edges as
zero-radius capsules (exact for points outside it). Arrays of capsules have a trailing axis
of 5: ``(ax, ay, bx, by, radius)``.
"""

from __future__ import annotations

import math

import numpy as np
from numba import guvectorize, njit, vectorize
from numpy.typing import NDArray

CAPSULE_WIDTH = 5
"""Floats per capsule: ax, ay, bx, by, radius."""


# error_model="numpy" here and below, as in envs.cost.terms: inf or NaN instead of raising,
# so callers' compiled code can inline these functions.
@njit(cache=True, error_model="numpy", inline="always")
def capsule_offset(
    x: float, y: float, capsule: NDArray[np.float64]
) -> tuple[float, float]:  # pragma: no cover - compiled
    """``(x, y)`` minus the nearest point of the segment of one capsule ``(5,)``."""
    ax, ay, bx, by = capsule[0], capsule[1], capsule[2], capsule[3]
    abx, aby = bx - ax, by - ay
    apx, apy = x - ax, y - ay
    length_sq = abx * abx + aby * aby
    t = 0.0
    if length_sq > 0.0:
        # Project onto the segment; a disc (a == b) keeps t = 0.
        t = min(1.0, max(0.0, (apx * abx + apy * aby) / length_sq))
    return apx - t * abx, apy - t * aby


@njit(cache=True, error_model="numpy")
def point_capsule_clearance(
    x: float, y: float, capsule: NDArray[np.float64], point_radius: float
) -> float:  # pragma: no cover - compiled
    """Clearance from a disc of ``point_radius`` centred at ``(x, y)`` to one capsule ``(5,)``."""
    dx, dy = capsule_offset(x, y, capsule)
    return math.sqrt(dx * dx + dy * dy) - capsule[4] - point_radius


@guvectorize(
    ["void(float64[:], float64[:], float64, float64[:])"],
    "(two),(five),()->()",
    nopython=True,
    cache=True,
)
def _clearance_kernel(
    point: NDArray[np.float64],
    capsule: NDArray[np.float64],
    point_radius: float,
    out: NDArray[np.float64],
) -> None:  # pragma: no cover - compiled
    out[0] = point_capsule_clearance(point[0], point[1], capsule, point_radius)


def capsule_clearance(
    points: NDArray[np.float64], capsules: NDArray[np.float64], point_radius: float = 0.0
) -> NDArray[np.float64]:
    """Surface-to-surface distance from discs centred at ``points`` to capsules.

    Negative values mean overlap. This is rho(q) of the paper's eq. (3), measured from the
    robot's surface rather than its centre (DESIGN.md section 4). Compiled with numba: one call
    costs about as much as a single numpy operation, so small (env) and large (optimiser)
    batches are both cheap.

    Args:
        points: ``(..., 2)`` disc centres.
        capsules: ``(..., K, 5)`` capsules; broadcast against ``points[..., None, :]``.
        point_radius: radius of the discs at ``points`` (the robot radius), metres.

    Returns:
        ``(..., K)`` clearances in metres.
    """
    points = np.asarray(points, dtype=np.float64)
    capsules = np.asarray(capsules, dtype=np.float64)
    return _clearance_kernel(points[..., None, :], capsules, float(point_radius))


def polygon_edges_as_capsules(vertices: NDArray[np.float64]) -> NDArray[np.float64]:
    """Edges of a closed polygon as zero-radius capsules, ``(V, 5)``."""
    vertices = np.asarray(vertices, dtype=np.float64)
    nxt = np.roll(vertices, -1, axis=0)
    return np.concatenate([vertices, nxt, np.zeros((len(vertices), 1))], axis=1)


def rotation_matrices(angles: NDArray[np.float64]) -> NDArray[np.float64]:
    """2D rotation matrices for an array of angles, ``(..., 2, 2)``."""
    c, s = np.cos(angles), np.sin(angles)
    return np.stack([np.stack([c, -s], axis=-1), np.stack([s, c], axis=-1)], axis=-2)


@njit(cache=True, error_model="numpy")
def wrapped_angle(angle: float) -> float:  # pragma: no cover - compiled
    """One angle wrapped to ``[-pi, pi)``."""
    return (angle + math.pi) % (2.0 * math.pi) - math.pi


@vectorize(["float64(float64)"], cache=True)
def _wrap_ufunc(angle: float) -> float:  # pragma: no cover - compiled
    return wrapped_angle(angle)


def wrap_angle(angles: NDArray[np.float64] | float) -> NDArray[np.float64]:
    """Wrap angles to ``[-pi, pi)``."""
    return _wrap_ufunc(angles)  # type: ignore[no-any-return]


def inverse_2x2(matrices: NDArray[np.float64]) -> NDArray[np.float64]:
    """Closed-form inverse of a stack of 2x2 matrices ``(..., 2, 2)``."""
    a, b = matrices[..., 0, 0], matrices[..., 0, 1]
    c, d = matrices[..., 1, 0], matrices[..., 1, 1]
    inv_det = 1.0 / (a * d - b * c)
    out = np.empty_like(matrices)
    out[..., 0, 0] = d * inv_det
    out[..., 0, 1] = -b * inv_det
    out[..., 1, 0] = -c * inv_det
    out[..., 1, 1] = a * inv_det
    return out
