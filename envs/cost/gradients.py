"""Derivatives of the terms of :mod:`envs.cost.terms` with respect to the robot's pose.

Each function returns the term's derivative along the robot's ``x`` and ``y`` (and ``theta``
where the term reads it), as the NMPFC's analytic gradient (:mod:`controllers.nmpfc.gradient`)
chains them through the predicted poses. They are the derivatives of exactly the functions in
:mod:`envs.cost.terms`, written beside one another so that a change of a term shows here too; a
test compares each with central differences of its term (``tests/envs/test_cost_gradients.py``).

The ``|.|`` and ``max(., 0)`` of the terms are differentiated where they are differentiable; at
a kink the subgradient with ``sign(0) = 0`` is taken (the solver reads signs only), and a
floored clearance has no derivative below its floor, as the floored term is flat there.

``(dx, dy)`` is always the target (or the point measured to) minus the robot.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np
from numba import njit
from numpy.typing import NDArray

from envs.cost.terms import Information, position_geometry, position_value

InformationGradient = tuple[float, float, float, float, float, float]
"""``d(xx, xy, yy)/dx`` then ``d(xx, xy, yy)/dy`` of an :data:`Information` (m^-3)."""


@njit(cache=True, error_model="numpy", inline="always")
def sign_or(value: float, otherwise: float) -> float:  # pragma: no cover - compiled
    """``+-1`` by the sign of ``value``, ``otherwise`` where it has none (zero or NaN)."""
    return 1.0 if value > 0 else (-1.0 if value < 0 else otherwise)


@njit(cache=True, error_model="numpy", inline="always")
def _sign(value: float) -> float:  # pragma: no cover - compiled
    return sign_or(value, 0.0)


@njit(cache=True, error_model="numpy", inline="always")
def length_gradient(
    dx: float, dy: float, extra_m: float, desired_distance_m: float
) -> tuple[float, float]:  # pragma: no cover - compiled
    """``d |D_val - (|(dx, dy)| + extra)| / d(x, y)``: the D term along a path of the straight
    length to ``(dx, dy)`` plus ``extra_m`` (0 for :func:`~envs.cost.terms.distance_value`)."""
    length = math.sqrt(dx * dx + dy * dy)
    scale = _sign(desired_distance_m - (length + extra_m)) / max(length, 1e-12)
    return scale * dx, scale * dy


@njit(cache=True, error_model="numpy", inline="always")
def orientation_gradient(
    angle: float, dx: float, dy: float
) -> tuple[float, float, float]:  # pragma: no cover - compiled
    """``d Or / d(x, y, theta)`` of :func:`~envs.cost.terms.orientation_value` from its
    ``angle`` ``wrapped_angle(theta - atan2(dy, dx))`` (Or is ``abs(angle)``)."""
    sign = _sign(angle)
    inverse_sq = 1.0 / max(dx * dx + dy * dy, 1e-24)
    return -sign * dy * inverse_sq, sign * dx * inverse_sq, sign


@njit(cache=True, error_model="numpy", inline="always")
def position_value_and_gradient(
    dx: float,
    dy: float,
    target_vx: float,
    target_vy: float,
    position_coefficient: float,
    static_target_speed_mps: float,
) -> tuple[float, float, float]:  # pragma: no cover - compiled
    """:func:`~envs.cost.terms.position_value` (bit for bit) and its ``d P / d(x, y)``."""
    value = position_value(
        dx, dy, target_vx, target_vy, position_coefficient, static_target_speed_mps
    )
    # The same geometry as the value's: the compiler computes it once.
    projection, distance, speed = position_geometry(dx, dy, target_vx, target_vy)
    denominator = distance * speed
    if speed <= static_target_speed_mps or denominator <= 1e-12:
        return value, 0.0, 0.0
    sign = _sign(position_coefficient + projection / denominator)
    # d cosine / d(dx, dy); the robot moves (dx, dy) the other way.
    along = projection / (distance * distance * denominator)
    return (
        value,
        -sign * (target_vx / denominator - along * dx),
        -sign * (target_vy / denominator - along * dy),
    )


@njit(cache=True, error_model="numpy", inline="always")
def aligned_information_gradient(
    dx: float, dy: float, coefficients: NDArray[np.float64]
) -> InformationGradient:  # pragma: no cover - compiled
    """``d(xx, xy, yy) / d(x, y)`` of one observer's information
    (:func:`envs.sensing.aligned_entries` with ``inverse``) at ``(dx, dy)`` from the target."""
    distance_sq = max(dx * dx + dy * dy, 1e-18)
    distance = math.sqrt(distance_sq)
    radial = coefficients[0] + coefficients[1] * distance
    lateral = coefficients[2] + coefficients[3] * distance
    along = 1.0 / (radial * radial)
    across = 1.0 / (lateral * lateral)
    # d along / d distance and d across / d distance, over the distance (d distance / d dx is
    # dx / distance).
    d_along = -2.0 * coefficients[1] * along / (radial * distance)
    d_across = -2.0 * coefficients[3] * across / (lateral * distance)
    spread = along - across
    cc = dx * dx / distance_sq
    cs = dx * dy / distance_sq
    fourth = distance_sq * distance_sq
    # Along d(dx) ...
    a_x, c_x = d_along * dx, d_across * dx
    cc_x = 2.0 * dx * dy * dy / fourth
    cs_x = dy * (dy * dy - dx * dx) / fourth
    # ... and along d(dy).
    a_y, c_y = d_along * dy, d_across * dy
    cc_y = -2.0 * dx * dx * dy / fourth
    cs_y = dx * (dx * dx - dy * dy) / fourth
    # The robot moving by +1 along an axis moves (dx, dy) by -1 along it.
    return (
        -(c_x + cc_x * spread + cc * (a_x - c_x)),
        -(cs_x * spread + cs * (a_x - c_x)),
        -(a_x - cc_x * spread - cc * (a_x - c_x)),
        -(c_y + cc_y * spread + cc * (a_y - c_y)),
        -(cs_y * spread + cs * (a_y - c_y)),
        -(a_y - cc_y * spread - cc * (a_y - c_y)),
    )


@njit(cache=True, error_model="numpy", inline="always")
def covariance_and_imbalance_gradient(
    information: Information,
    gradient: InformationGradient,
    single_robot_determinant: float,
) -> tuple[float, float, float, float]:  # pragma: no cover - compiled
    """``d C / d(x, y)`` and ``d I / d(x, y)`` (:func:`~envs.cost.terms.covariance_value`,
    :func:`~envs.cost.terms.imbalance_value`) of the merged ``information`` whose derivative
    is ``gradient`` (only this robot's share moves)."""
    xx, xy, yy = information
    xx_x, xy_x, yy_x, xx_y, xy_y, yy_y = gradient
    determinant = xx * yy - xy * xy
    # d C = -C d det / det.
    scale = -1.0 / (determinant * single_robot_determinant * determinant)
    trace = xx + yy
    difference = xx - yy
    numerator = difference * difference + 4.0 * xy * xy
    trace_sq = trace * trace
    return (
        scale * (xx_x * yy + xx * yy_x - 2.0 * xy * xy_x),
        scale * (xx_y * yy + xx * yy_y - 2.0 * xy * xy_y),
        (2.0 * difference * (xx_x - yy_x) + 8.0 * xy * xy_x) / trace_sq
        - 2.0 * numerator * (xx_x + yy_x) / (trace_sq * trace),
        (2.0 * difference * (xx_y - yy_y) + 8.0 * xy * xy_y) / trace_sq
        - 2.0 * numerator * (xx_y + yy_y) / (trace_sq * trace),
    )


@njit(cache=True, error_model="numpy", inline="always")
def avoidance_slope(
    clearance: float, influence_m: float, form: int, min_clearance_m: float
) -> float:  # pragma: no cover - compiled
    """``d / d clearance`` of :func:`~envs.cost.terms.avoidance_value`."""
    if form == 0:
        return -1.0 / influence_m if 1.0 - clearance / influence_m > 0.0 else 0.0
    if clearance <= min_clearance_m:
        return 0.0
    if form == 1:
        return -2.0 / (clearance * clearance * clearance)
    if clearance <= influence_m:
        return -(1.0 / clearance - 1.0 / influence_m) / (clearance * clearance)
    return 0.0


@njit(cache=True, error_model="numpy", inline="always")
def obstacle_slope(cost: Any, clearance: float) -> float:  # pragma: no cover - compiled
    """``d / d clearance`` of :func:`~envs.cost.terms.obstacle_value`."""
    slope = avoidance_slope(
        clearance, cost.obstacle_distance_m, cost.avoidance_form, cost.min_clearance_m
    )
    if cost.obstacle_barrier_m > 0.0 and cost.obstacle_barrier_m - clearance > 0.0:
        slope -= (cost.repulsion_boost - 1.0) / cost.obstacle_distance_m
    return slope


@njit(cache=True, error_model="numpy", inline="always")
def effort_gradient(
    controls: NDArray[np.float64],
    previous_control: NDArray[np.float64],
    weight: float,
    out: NDArray[np.float64],
) -> None:  # pragma: no cover - compiled
    """``weight * d CE / d controls`` of :func:`~envs.cost.terms.effort_value`, added to
    ``out`` ``(Nc * 3,)`` (the flat plan)."""
    for i in range(controls.shape[0]):
        for k in range(3):
            before = previous_control[k] if i == 0 else controls[i - 1, k]
            sign = weight * _sign(controls[i, k] - before)
            out[3 * i + k] += sign
            if i > 0:
                out[3 * (i - 1) + k] -= sign
