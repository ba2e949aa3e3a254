"""The stage cost of eq. (1), assembled once: the env's reward and the NMPFC's objective call it.

:func:`stage_values` evaluates the unweighted state terms of one robot at one state;
:func:`zone_weights` is the protection-zone switch (paper sections 4.1, 4.2): when a mate (or an
obstacle) is inside its protection clearance *now*, the attraction weights (C, D, Or, P) are
multiplied by ``attraction_cut`` and the repulsion weight (M, or Ob) by ``repulsion_boost``; they
are restored as soon as the zone is clear. Both read the parameters from one
:data:`envs.cost.COST_RECORD`.

The env's reward is :func:`team_weighted_terms`: the stage at the true state, every robot taking
part in every mate slot, with the weights switched by the zones at that state. The NMPFC runs
:func:`stage_values` over robots x candidates x horizon steps (:mod:`controllers.nmpfc.cost`) with
the weights switched once per solve from the clearances now (:func:`switched_weights`), or at
every predicted state as the reward does (:func:`predicted_zone_factors`, the expert's option).

The distance term is the one term whose reading differs between the two, so it is an argument:
the reward measures the straight line to the target (:func:`envs.cost.terms.distance_value`), the
expert the way round the obstacles it knows (:mod:`controllers.planning`).
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np
from numba import njit
from numpy.typing import NDArray

from envs.cost.terms import (
    Information,
    avoidance_value,
    covariance_value,
    distance_value,
    effort_value,
    imbalance_value,
    information_sum,
    mate_clearance_value,
    merged_entries,
    obstacle_value,
    orientation_value,
    position_value,
    target_clearance_value,
)
from envs.geometry import point_capsule_clearance

# ``cost`` below is a COST_RECORD element (numba's Record): the kernels that take the
# one-element array pass ``cost[0]`` to these inlined functions.


@njit(cache=True, error_model="numpy", inline="always")
def stage_values(
    cost: Any,
    x: float,
    y: float,
    theta: float,
    target_x: float,
    target_y: float,
    target_vx: float,
    target_vy: float,
    information: Information,
    distance: float,
    mates_xy: NDArray[np.float64],
    mate_mask: NDArray[np.bool_],
    capsules: NDArray[np.float64],
    capsule_mask: NDArray[np.bool_],
    robot_radius_m: float,
    capsule_clearance: NDArray[np.float64],
) -> tuple[
    float, float, float, float, float, float, float, float, float
]:  # pragma: no cover - compiled
    """The unweighted state terms of one robot at pose ``(x, y, theta)``.

    Args:
        cost: the parameters, a :data:`envs.cost.COST_RECORD` element.
        x, y, theta: the robot's pose (m, m, rad).
        target_x, target_y: the target's position (m).
        target_vx, target_vy: the target's velocity (m/s).
        information: the merged information of every robot taking part, this one included
            (:func:`envs.cost.terms.merged_entries`).
        distance: the D term, as the caller measures the way to the target.
        mates_xy: ``(M, >= 2)`` mates' positions (m); only the first two columns are read.
        mate_mask: ``(M,)`` which mate slots are real.
        capsules: ``(K, 5)`` obstacles.
        capsule_mask: ``(K,)`` which obstacles are real.
        robot_radius_m: clearances are measured from the robot's surface (m).
        capsule_clearance: ``(K,)`` output, the clearance to each real obstacle (m).

    Returns:
        C, D, Or, P, M, Ob (over the obstacles as ``cost.obstacle_aggregate`` says, plus the
        target's share where ``cost.target_clearance_m`` is set), the
        information balance I, and how deep the deepest mate and the deepest obstacle are
        inside their protection zones (:func:`zone_depth`: 0 outside, 1 at the paper's switch).
    """
    dx, dy = target_x - x, target_y - y
    form, floor = cost.avoidance_form, cost.min_clearance_m
    mates = 0.0
    mate_in = 0.0
    for j in range(mate_mask.shape[0]):
        if mate_mask[j]:
            clearance = mate_clearance_value(mates_xy[j, 0] - x, mates_xy[j, 1] - y, robot_radius_m)
            mates += avoidance_value(clearance, cost.mate_distance_m, form, floor)
            mate_in = max(mate_in, zone_depth(clearance, cost.mate_protection_m, cost.zone_ramp_m))
    obstacles = 0.0
    obstacle_in = 0.0
    summed = cost.obstacle_aggregate == 0
    nearest = math.inf
    for k in range(capsule_mask.shape[0]):
        if capsule_mask[k]:
            clearance = point_capsule_clearance(x, y, capsules[k], robot_radius_m)
            capsule_clearance[k] = clearance
            if summed:
                obstacles += obstacle_value(cost, clearance)
            elif clearance < nearest:
                nearest = clearance
            obstacle_in = max(
                obstacle_in, zone_depth(clearance, cost.obstacle_protection_m, cost.zone_ramp_m)
            )
    if not summed and nearest < math.inf:
        # Every form is non-increasing in the clearance: the nearest capsule's is the largest.
        obstacles = obstacle_value(cost, nearest)
    if cost.target_clearance_m > 0.0:
        obstacles += cost.target_clearance_gain * target_clearance_value(
            dx, dy, robot_radius_m, cost.target_clearance_m
        )
    return (
        covariance_value(information, cost.single_robot_determinant),
        distance,
        orientation_value(theta, dx, dy),
        position_value(
            dx,
            dy,
            target_vx,
            target_vy,
            cost.position_coefficient,
            cost.static_target_speed_mps,
        ),
        mates,
        obstacles,
        imbalance_value(information),
        mate_in,
        obstacle_in,
    )


@njit(cache=True, error_model="numpy", inline="always")
def zone_depth(clearance: float, protection_m: float, ramp_m: float) -> float:  # pragma: no cover
    """How far inside its protection zone a clearance is: 0 outside (``clearance >=
    protection_m``, or NaN), 1 from ``ramp_m`` inside on, linear between (``ramp_m`` 0: the
    paper's switch, 0 or 1)."""
    if not clearance < protection_m:
        return 0.0
    if ramp_m <= 0.0:
        return 1.0
    return min(1.0, (protection_m - clearance) / ramp_m)


@njit(cache=True, error_model="numpy", inline="always")
def _graded(depth: float, factor: float) -> float:  # pragma: no cover - compiled
    """1 at depth 0, ``factor`` at depth 1 (both exactly), and between the smoothstep ``3 d^2 -
    2 d^3`` of the way: flat at both ends, so the cost has no kink at the zone's edge or at the
    ramp's depth."""
    if depth >= 1.0:
        return factor
    if depth <= 0.0:
        return 1.0
    return 1.0 + depth * depth * (3.0 - 2.0 * depth) * (factor - 1.0)


@njit(cache=True, error_model="numpy", inline="always")
def graded_slope(depth: float, ramp_m: float) -> float:  # pragma: no cover - compiled
    """``d / d clearance`` of the smoothstep that :func:`_graded` applies at ``depth``
    (:func:`zone_depth` of a clearance, over a ramp of ``ramp_m``); a factor's slope is this
    times ``factor - 1``. 0 outside the ramp, and with the paper's switch (a step, flat on either
    side)."""
    if ramp_m <= 0.0 or not 0.0 < depth < 1.0:
        return 0.0
    # depth = (protection - clearance) / ramp, so d depth / d clearance = -1 / ramp.
    return -6.0 * depth * (1.0 - depth) / ramp_m


@njit(cache=True, error_model="numpy", inline="always")
def zone_factors(
    cost: Any, mate_in: float, obstacle_in: float
) -> tuple[float, float, float]:  # pragma: no cover - compiled
    """The protection-zone switch: the factors on the attraction weights (C, D, Or, P), on M
    and on Ob, from the depths inside the mate and the obstacle zones (:func:`zone_depth`).

    At depth 1 the attraction factor is ``attraction_cut`` and the repulsion factor
    ``repulsion_boost``; between 0 and 1 a factor is graded smoothly
    (``CostParams.zone_ramp_m``, :func:`_graded`); outside every zone, and with
    ``protection_zones`` off, every factor is 1.0.
    """
    if not cost.protection_zones:
        return 1.0, 1.0, 1.0
    return (
        _graded(max(mate_in, obstacle_in), cost.attraction_cut),
        _graded(mate_in, cost.repulsion_boost),
        _graded(obstacle_in, cost.repulsion_boost),
    )


@njit(cache=True, error_model="numpy", inline="always")
def predicted_zone_factors(
    cost: Any, mate_in: float, obstacle_in: float
) -> tuple[float, float, float]:  # pragma: no cover - compiled
    """The expert's zone factors of one predicted state: :func:`zone_factors` at its depths
    where its zones switch per predicted state (``cost.zones_predicted``), else 1.0, the
    weights of the solve being switched already from the clearances now."""
    if cost.zones_predicted:
        return zone_factors(cost, mate_in, obstacle_in)
    return 1.0, 1.0, 1.0


@njit(cache=True, error_model="numpy", inline="always")
def zone_weights(
    cost: Any, mate_in: float, obstacle_in: float, out: NDArray[np.float64]
) -> None:  # pragma: no cover - compiled
    """The weights ``(7,)`` in :data:`envs.cost.TERM_KEYS` order after the protection-zone switch
    (:func:`zone_factors`) at the depths ``mate_in`` and ``obstacle_in``. A factor of 1.0 leaves
    a weight as it is, so outside every zone these are the nominal weights, bit for bit.
    """
    attraction, repulsion_mates, repulsion_obstacles = zone_factors(cost, mate_in, obstacle_in)
    for t in range(4):
        out[t] = attraction * cost.weights[t]
    out[4] = repulsion_mates * cost.weights[4]
    out[5] = repulsion_obstacles * cost.weights[5]
    out[6] = 1.0 * cost.weights[6]


@njit(cache=True, error_model="numpy")
def team_weighted_terms(
    robot_pose: NDArray[np.float64],
    target_xy: NDArray[np.float64],
    target_velocity: NDArray[np.float64],
    capsules: NDArray[np.float64],
    command: NDArray[np.float64],
    previous_command: NDArray[np.float64],
    robot_radius_m: float,
    cost_record: NDArray[Any],
    terms: NDArray[np.float64],
    capsule_clearance_now: NDArray[np.float64],
    target_distance_m: NDArray[np.float64],
) -> float:  # pragma: no cover - compiled
    """Weighted stage-cost terms of every robot of a team at the true state: the env's reward.

    Args:
        robot_pose: ``(N, 3)`` x, y, theta of every robot.
        target_xy: ``(2,)`` target position.
        target_velocity: ``(2,)`` target velocity.
        capsules: ``(K, 5)`` obstacle capsules.
        command: ``(N, 3)`` command applied this step (SI units).
        previous_command: ``(N, 3)`` command applied the step before.
        robot_radius_m: robot radius (m).
        cost_record: :func:`envs.cost.compile_cost`.
        terms: ``(N, 7)`` output, weighted terms in :data:`envs.cost.TERM_KEYS` order.
        capsule_clearance_now: ``(N, K)`` output, clearance from each robot to each capsule (m).
        target_distance_m: ``(N,)`` output, distance from each robot to the target (m), by
            ``hypot`` as ``np.hypot`` computes it.

    Returns:
        The C term (unweighted): the same for the whole team.
    """
    cost = cost_record[0]
    n = robot_pose.shape[0]
    coefficients = cost.noise_coefficients
    tx, ty = target_xy[0], target_xy[1]
    # With every robot taking part the merged information is the same for the whole team.
    others = np.ones(n - 1, dtype=np.bool_)
    information = merged_entries(
        tx - robot_pose[0, 0],
        ty - robot_pose[0, 1],
        information_sum(robot_pose[1:, 0:2], others, tx, ty, coefficients),
        coefficients,
    )
    mates = np.ones(n, dtype=np.bool_)
    every_capsule = np.ones(capsules.shape[0], dtype=np.bool_)
    weights = np.empty(7)
    team_c = 0.0
    for i in range(n):
        x, y = robot_pose[i, 0], robot_pose[i, 1]
        dx, dy = tx - x, ty - y
        target_distance_m[i] = math.hypot(dx, dy)
        mates[i] = False
        c, d, orientation, position, m, ob, _, mate_in, obstacle_in = stage_values(
            cost,
            x,
            y,
            robot_pose[i, 2],
            tx,
            ty,
            target_velocity[0],
            target_velocity[1],
            information,
            distance_value(dx, dy, cost.desired_distance_m),
            robot_pose,
            mates,
            capsules,
            every_capsule,
            robot_radius_m,
            capsule_clearance_now[i],
        )
        mates[i] = True
        team_c = c
        zone_weights(cost, mate_in, obstacle_in, weights)
        terms[i, 0] = c * weights[0]
        terms[i, 1] = d * weights[1]
        terms[i, 2] = orientation * weights[2]
        terms[i, 3] = position * weights[3]
        terms[i, 4] = m * weights[4]
        terms[i, 5] = ob * weights[5]
        terms[i, 6] = effort_value(command[i : i + 1], previous_command[i]) * weights[6]
    return team_c


@njit(cache=True, error_model="numpy")
def switched_weights(
    cost_record: NDArray[Any],
    mates_xy: NDArray[np.float64],
    mate_mask: NDArray[np.bool_],
    obstacle_clearance: NDArray[np.float64],
    capsule_mask: NDArray[np.bool_],
    robot_radius_m: float,
    out: NDArray[np.float64],
) -> None:  # pragma: no cover - compiled
    """:func:`zone_weights` of ``B`` robots ``(B, 7)`` from their surroundings now.

    Args:
        cost_record: :func:`envs.cost.compile_cost`.
        mates_xy: ``(B, M, 2)`` mates relative to each robot (m).
        mate_mask: ``(B, M)`` which mate slots are real.
        obstacle_clearance: ``(B, K)`` clearance from each robot to each obstacle (m).
        capsule_mask: ``(B, K)`` which obstacles are real.
        robot_radius_m: robot radius (m).
        out: ``(B, 7)`` output.
    """
    cost = cost_record[0]
    for b in range(out.shape[0]):
        mate_in = 0.0
        for j in range(mate_mask.shape[1]):
            if mate_mask[b, j]:
                clearance = mate_clearance_value(
                    mates_xy[b, j, 0], mates_xy[b, j, 1], robot_radius_m
                )
                mate_in = max(
                    mate_in, zone_depth(clearance, cost.mate_protection_m, cost.zone_ramp_m)
                )
        obstacle_in = 0.0
        for k in range(capsule_mask.shape[1]):
            if capsule_mask[b, k]:
                depth = zone_depth(
                    obstacle_clearance[b, k], cost.obstacle_protection_m, cost.zone_ramp_m
                )
                obstacle_in = max(obstacle_in, depth)
        zone_weights(cost, mate_in, obstacle_in, out[b])
