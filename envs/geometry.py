"""Vectorised planar geometry shared by the world, the sensors and the cost.

Every obstacle is described to controllers as a *capsule*: the set of points within
``radius`` of the segment ``a-b``. A disc is a capsule with ``a == b``; a wall of thickness
``t`` is a capsule of radius ``t / 2``; a convex polygon is the union of its edges as
zero-radius capsules (exact for points outside it). Arrays of capsules have a trailing axis
of 5: ``(ax, ay, bx, by, radius)``.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

CAPSULE_WIDTH = 5
"""Floats per capsule: ax, ay, bx, by, radius."""


def point_segment_distance(
    points: NDArray[np.float64], seg_a: NDArray[np.float64], seg_b: NDArray[np.float64]
) -> NDArray[np.float64]:
    """Euclidean distance from points to segments, broadcast over leading axes.

    Args:
        points: ``(..., 2)`` query points.
        seg_a: ``(..., 2)`` segment start points.
        seg_b: ``(..., 2)`` segment end points.

    Returns:
        ``(...)`` distances in metres.
    """
    ab = seg_b - seg_a
    ap = points - seg_a
    length_sq = np.sum(ab * ab, axis=-1)
    # Degenerate segments (discs) have zero length: project onto the start point.
    safe_length_sq = np.where(length_sq > 0.0, length_sq, 1.0)
    t = np.clip(np.sum(ap * ab, axis=-1) / safe_length_sq, 0.0, 1.0)
    t = np.where(length_sq > 0.0, t, 0.0)
    closest = seg_a + t[..., None] * ab
    diff = points - closest
    return np.sqrt(np.sum(diff * diff, axis=-1))


def capsule_clearance(
    points: NDArray[np.float64], capsules: NDArray[np.float64], point_radius: float = 0.0
) -> NDArray[np.float64]:
    """Surface-to-surface distance from discs centred at ``points`` to capsules.

    Negative values mean overlap. This is rho(q) of the paper's eq. (3), measured from the
    robot's surface rather than its centre (DESIGN.md section 4).

    Args:
        points: ``(..., 2)`` disc centres.
        capsules: ``(..., K, 5)`` capsules; broadcast against ``points[..., None, :]``.
        point_radius: radius of the discs at ``points`` (the robot radius), metres.

    Returns:
        ``(..., K)`` clearances in metres.
    """
    p = points[..., None, :]
    dist = point_segment_distance(p, capsules[..., 0:2], capsules[..., 2:4])
    return dist - capsules[..., 4] - point_radius


def polygon_edges_as_capsules(vertices: NDArray[np.float64]) -> NDArray[np.float64]:
    """Edges of a closed polygon as zero-radius capsules, ``(V, 5)``."""
    vertices = np.asarray(vertices, dtype=np.float64)
    nxt = np.roll(vertices, -1, axis=0)
    return np.concatenate([vertices, nxt, np.zeros((len(vertices), 1))], axis=1)


def rotation_matrices(angles: NDArray[np.float64]) -> NDArray[np.float64]:
    """2D rotation matrices for an array of angles, ``(..., 2, 2)``."""
    c, s = np.cos(angles), np.sin(angles)
    return np.stack([np.stack([c, -s], axis=-1), np.stack([s, c], axis=-1)], axis=-2)


def wrap_angle(angles: NDArray[np.float64] | float) -> NDArray[np.float64]:
    """Wrap angles to ``[-pi, pi)``."""
    return (np.asarray(angles) + np.pi) % (2.0 * np.pi) - np.pi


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
