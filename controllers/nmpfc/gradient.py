"""The analytic gradient of the NMPFC objective with respect to the flat plan.

``dJ/dU = sum_i dstage_i/dpose_i . dpose_i/dU + w_CE dCE/dU``: the poses' derivatives come from
the rollout's own recursion in forward mode (:func:`envs.kinematics.integrate_tangents`), each
stage's derivative along the robot's pose from the terms' derivatives
(:mod:`envs.cost.gradients`) and, for the D term, from the distance the expert reads (the
field's bilinear interpolation, the detour's path or the straight line; :func:`_distance_gradient`
mirrors :func:`controllers.nmpfc.cost._stage_at`). Where the protection zones switch once per
solve from the clearances now, the weights carry no derivative; where they switch at every
predicted state, the zones' factors are functions of that state's clearances, and their slope
inside a graded zone (``zone_ramp_m``) is part of the derivative.

:func:`stage_terms_and_gradient` gives a stage's terms and their derivative from one pass over
the mates and the obstacles, so the fused solve (:func:`controllers.nmpfc.cost._value_and_gradient`)
takes a candidate's value and gradient from one rollout in forward mode and one pass over the
stages, where the central differences of ``2 n`` perturbations take ``2 n + 1`` values (13 for
the default two controls). The solver reads the gradient's signs only, so the two agree
wherever the cost is smooth on the scale of the difference spacing; at a kink of a ``|.|``
term the subgradient with ``sign(0) = 0`` stands where differences would average the two
slopes.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np
from numba import njit
from numpy.typing import NDArray

from controllers.planning import STATUS_OK as PLAN_OK
from envs.cost.gradients import (
    aligned_information_gradient,
    avoidance_slope,
    covariance_and_imbalance_gradient,
    length_gradient,
    obstacle_slope,
    orientation_gradient,
    position_value_and_gradient,
)
from envs.cost.stage import graded_slope, predicted_zone_factors, zone_depth
from envs.cost.terms import (
    avoidance_value,
    covariance_value,
    imbalance_value,
    mate_clearance_value,
    merged_entries,
    obstacle_value,
    target_clearance_value,
)
from envs.geometry import capsule_offset, wrapped_angle


@njit(cache=True, error_model="numpy", inline="always")
def _field_gradient(
    values: NDArray[np.float64],
    sees: NDArray[np.bool_],
    ox: float,
    oy: float,
    nx: int,
    ny: int,
    h: float,
    x: float,
    y: float,
    target_x: float,
    target_y: float,
    desired: float,
) -> tuple[float, float]:  # pragma: no cover - compiled
    """``d / d(x, y)`` of :func:`controllers.planning.field_value`, branch for branch: in a
    cell partly in sight, the corners in sight carry the straight term's own slope."""
    dx, dy = target_x - x, target_y - y
    fx = (x - ox) / h
    fy = (y - oy) / h
    ix = int(math.floor(fx))
    iy = int(math.floor(fy))
    if ix < 0 or iy < 0 or ix >= nx - 1 or iy >= ny - 1:
        return length_gradient(dx, dy, 0.0, desired)
    if sees[iy, ix] and sees[iy, ix + 1] and sees[iy + 1, ix] and sees[iy + 1, ix + 1]:
        return length_gradient(dx, dy, 0.0, desired)
    wx, wy = fx - ix, fy - iy
    straight = abs(desired - math.sqrt(dx * dx + dy * dy))
    straight_x, straight_y = length_gradient(dx, dy, 0.0, desired)
    total = weight = 0.0
    total_x = total_y = weight_x = weight_y = 0.0
    for cy in range(2):
        for cx in range(2):
            v = values[iy + cy, ix + cx]
            if v < np.inf:
                along_x = wx if cx else 1.0 - wx
                along_y = wy if cy else 1.0 - wy
                slope_x = (1.0 if cx else -1.0) / h * along_y
                slope_y = along_x * (1.0 if cy else -1.0) / h
                if sees[iy + cy, ix + cx]:
                    v = straight
                    total_x += along_x * along_y * straight_x
                    total_y += along_x * along_y * straight_y
                total += along_x * along_y * v
                weight += along_x * along_y
                total_x += slope_x * v
                total_y += slope_y * v
                weight_x += slope_x
                weight_y += slope_y
    if weight <= 1e-9:
        return length_gradient(dx, dy, 0.0, desired)
    return (
        (total_x * weight - total * weight_x) / (weight * weight),
        (total_y * weight - total * weight_y) / (weight * weight),
    )


@njit(cache=True, error_model="numpy", inline="always")
def _distance_gradient(
    cost: Any,
    field_resolution_m: float,
    b: int,
    i: int,
    x: float,
    y: float,
    scene: Any,
) -> tuple[float, float]:  # pragma: no cover - compiled
    """``d D / d(x, y)`` of the distance :func:`controllers.nmpfc.cost._stage_at` reads."""
    target_x, target_y = scene.target_xy[b, i, 0], scene.target_xy[b, i, 1]
    if scene.field_status[b] == PLAN_OK:
        return _field_gradient(
            scene.field_values[b],
            scene.field_sees[b],
            scene.field_origin[b, 0],
            scene.field_origin[b, 1],
            scene.field_shape[b, 0],
            scene.field_shape[b, 1],
            field_resolution_m,
            x,
            y,
            target_x,
            target_y,
            cost.desired_distance_m,
        )
    point_x, point_y = scene.attraction_anchor[b, i, 0], scene.attraction_anchor[b, i, 1]
    extra = scene.detour_remaining_m[b, i] if scene.blocked[b] else 0.0
    return length_gradient(point_x - x, point_y - y, extra, cost.desired_distance_m)


@njit(cache=True, error_model="numpy", inline="always")
def stage_terms_and_gradient(
    cost: Any,
    robot_radius_m: float,
    field_resolution_m: float,
    b: int,
    i: int,
    x: float,
    y: float,
    theta: float,
    mates_information: tuple[float, float, float],
    distance: float,
    weights: NDArray[np.float64],
    scene: Any,
) -> tuple[
    tuple[float, float, float, float, float, float, float],
    tuple[float, float, float],
    tuple[float, float, float],
]:  # pragma: no cover - compiled
    """Robot ``b``'s state terms at step ``i``, ``d / d(x, y, theta)`` of their weighted sum and
    the stage's protection-zone factors, from one pass over the mates and the obstacles.

    The terms C, D, Or, P, M, Ob and I are those of :func:`controllers.nmpfc.cost._stage_at`
    bit for bit (the same operations of :mod:`envs.cost.terms` in the same order, ``distance``
    its D), and the factors those of :func:`envs.cost.stage.predicted_zone_factors`; the
    derivative is of the sum :func:`controllers.nmpfc.cost._candidate_cost` adds up, with
    ``weights`` ``(7,)`` times the factors. Where the zones switch per predicted state the
    factors depend on the pose through the deepest mate's and the deepest obstacle's
    clearance: graded over ``zone_ramp_m`` they have a slope there
    (:func:`envs.cost.stage.graded_slope`), which the derivative carries; the paper's switch (a
    ramp of 0) is a step, flat on either side.
    """
    target_x, target_y = scene.target_xy[b, i, 0], scene.target_xy[b, i, 1]
    dx, dy = target_x - x, target_y - y
    coefficients = cost.noise_coefficients
    information = merged_entries(dx, dy, mates_information, coefficients)
    c_x, c_y, i_x, i_y = covariance_and_imbalance_gradient(
        information,
        aligned_information_gradient(dx, dy, coefficients),
        cost.single_robot_determinant,
    )
    d_x, d_y = _distance_gradient(cost, field_resolution_m, b, i, x, y, scene)
    # orientation_value's angle, kept for its sign.
    angle = wrapped_angle(theta - math.atan2(dy, dx))
    o_x, o_y, o_theta = orientation_gradient(angle, dx, dy)
    target_vx, target_vy = scene.target_velocity[b, 0], scene.target_velocity[b, 1]
    position, p_x, p_y = position_value_and_gradient(
        dx, dy, target_vx, target_vy, cost.position_coefficient, cost.static_target_speed_mps
    )
    form, floor = cost.avoidance_form, cost.min_clearance_m
    mates = m_x = m_y = 0.0
    mates_xy, mate_mask = scene.mates_xy[b, i], scene.mate_mask[b]
    # The first mate of least clearance, and the clearance's slope along (x, y).
    least_mate, least_mate_x, least_mate_y = math.inf, 0.0, 0.0
    for j in range(mate_mask.shape[0]):
        if mate_mask[j]:
            away_x, away_y = mates_xy[j, 0] - x, mates_xy[j, 1] - y
            clearance = mate_clearance_value(away_x, away_y, robot_radius_m)
            mates += avoidance_value(clearance, cost.mate_distance_m, form, floor)
            slope = avoidance_slope(clearance, cost.mate_distance_m, form, floor)
            # The clearance shrinks as the robot moves towards the mate.
            length = max(math.sqrt(away_x * away_x + away_y * away_y), 1e-12)
            if slope != 0.0:
                scale = -slope / length
                m_x += scale * away_x
                m_y += scale * away_y
            if clearance < least_mate:
                least_mate, least_mate_x, least_mate_y = (
                    clearance,
                    -away_x / length,
                    -away_y / length,
                )
    obstacles = ob_x = ob_y = 0.0
    capsules, capsule_mask = scene.capsules[b], scene.capsule_mask[b]
    summed = cost.obstacle_aggregate == 0
    # The first capsule of least clearance, and its direction: Ob's under "nearest", and the
    # deepest obstacle zone's.
    nearest, nearest_x, nearest_y, nearest_length = math.inf, 0.0, 0.0, 0.0
    for k in range(capsule_mask.shape[0]):
        if capsule_mask[k]:
            # point_capsule_clearance and its direction from one projection.
            away_x, away_y = capsule_offset(x, y, capsules[k])
            length = math.sqrt(away_x * away_x + away_y * away_y)
            clearance = length - capsules[k, 4] - robot_radius_m
            if clearance < nearest:
                nearest, nearest_x, nearest_y, nearest_length = (
                    clearance,
                    away_x,
                    away_y,
                    length,
                )
            if not summed:
                continue
            obstacles += obstacle_value(cost, clearance)
            slope = obstacle_slope(cost, clearance)
            if slope != 0.0:
                scale = slope / max(length, 1e-12)
                ob_x += scale * away_x
                ob_y += scale * away_y
    if not summed and nearest < math.inf:
        # The gradient of the min is the nearest capsule's (stage_values' Ob, bit for bit).
        obstacles = obstacle_value(cost, nearest)
        slope = obstacle_slope(cost, nearest)
        if slope != 0.0:
            scale = slope / max(nearest_length, 1e-12)
            ob_x = scale * nearest_x
            ob_y = scale * nearest_y
    influence = cost.target_clearance_m
    if influence > 0.0:
        gain = cost.target_clearance_gain
        share = gain * target_clearance_value(dx, dy, robot_radius_m, influence)
        obstacles += share
        if share > 0.0:
            # The share grows as the robot moves towards the target, (dx, dy) away.
            scale = gain / (influence * max(math.sqrt(dx * dx + dy * dy), 1e-12))
            ob_x += scale * dx
            ob_y += scale * dy
    terms = (
        covariance_value(information, cost.single_robot_determinant),
        distance,
        abs(angle),
        position,
        mates,
        obstacles,
        imbalance_value(information),
    )
    mate_in = zone_depth(least_mate, cost.mate_protection_m, cost.zone_ramp_m)
    obstacle_in = zone_depth(nearest, cost.obstacle_protection_m, cost.zone_ramp_m)
    factors = predicted_zone_factors(cost, mate_in, obstacle_in)
    attraction, repulsion_mates, repulsion_obstacles = factors
    w_c, w_d = weights[0] * attraction, weights[1] * attraction
    w_o, w_p = weights[2] * attraction, weights[3] * attraction
    w_m, w_ob = weights[4] * repulsion_mates, weights[5] * repulsion_obstacles
    balance = w_c * cost.information_balance
    g_x = w_c * c_x + w_d * d_x + w_o * o_x + w_p * p_x + w_m * m_x + w_ob * ob_x + balance * i_x
    g_y = w_c * c_y + w_d * d_y + w_o * o_y + w_p * p_y + w_m * m_y + w_ob * ob_y + balance * i_y
    if cost.zones_predicted and cost.protection_zones:
        # The factors' own slopes: (factor - 1) times the ramp's slope along the clearance
        # (graded_slope) times the clearance's slope along (x, y).
        ramp = cost.zone_ramp_m
        mate_slope = graded_slope(mate_in, ramp)
        obstacle_slope_along = graded_slope(obstacle_in, ramp) / max(nearest_length, 1e-12)
        mate_dx, mate_dy = mate_slope * least_mate_x, mate_slope * least_mate_y
        obstacle_dx = obstacle_slope_along * nearest_x
        obstacle_dy = obstacle_slope_along * nearest_y
        # The attraction factor follows the deeper zone.
        deeper_dx, deeper_dy = (
            (mate_dx, mate_dy) if mate_in >= obstacle_in else (obstacle_dx, obstacle_dy)
        )
        attracted = (
            weights[0] * (terms[0] + cost.information_balance * terms[6])
            + weights[1] * terms[1]
            + weights[2] * terms[2]
            + weights[3] * terms[3]
        )
        cut = cost.attraction_cut - 1.0
        boost = cost.repulsion_boost - 1.0
        g_x += cut * deeper_dx * attracted + boost * (
            mate_dx * weights[4] * terms[4] + obstacle_dx * weights[5] * terms[5]
        )
        g_y += cut * deeper_dy * attracted + boost * (
            mate_dy * weights[4] * terms[4] + obstacle_dy * weights[5] * terms[5]
        )
    return terms, (g_x, g_y, w_o * o_theta), factors


@njit(cache=True, error_model="numpy", inline="always")
def chain_stage_gradient(
    pose_gradient: tuple[float, float, float],
    tangents: NDArray[np.float64],
    out: NDArray[np.float64],
) -> None:  # pragma: no cover - compiled
    """Add ``pose_gradient`` ``d / d(x, y, theta)`` times one step's pose ``tangents``
    ``(3, Nc * 3)`` (:func:`envs.kinematics.integrate_tangents`) to ``out`` ``(Nc * 3,)``."""
    g_x, g_y, g_theta = pose_gradient
    for j in range(out.shape[0]):
        out[j] += g_x * tangents[0, j] + g_y * tangents[1, j] + g_theta * tangents[2, j]
