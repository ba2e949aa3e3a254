"""The terms of eq. (1), each as a compiled function of one state.

These are the only definitions of the terms: :mod:`envs.cost.stage` assembles them into the stage
cost that both the env's reward and the NMPFC's objective evaluate. Readings taken (DESIGN.md
section 4):

===== =================================================== =====================================
key   term (unweighted)                                   note
===== =================================================== =====================================
C     det(Sigma_merged) / det(Sigma_one robot at D_val)   information-form fusion of all robots
D     abs(D_val - d)                                      absolute value: the paper's typo fixed
Or    abs(wrap(theta - bearing to target))                predicted heading vs predicted bearing
P     abs(P_val + p_hat . v_hat)                          zero when the target is (nearly) still
M     sum_j max(1 - c_j / D_M, 0)                         c_j: clearance between robot surfaces
Ob    sum_l max(1 - rho_l / D_O, 0)                       rho_l: clearance from robot surface;
                                                          plus max(1 - c_T / D_T, 0) where D_T > 0
CE    sum_i abs(U_i - U_(i-1)), 1-norm                    U_(-1): the command applied last step
===== =================================================== =====================================

The avoidance terms M and Ob also come in the paper's other two forms for the ablation:
``inverse_square`` (eq. 4, ``(1 / c)^2``, generalised to any number of mates) and ``repulsive``
(eq. 2, ``0.5 (1 / c - 1 / rho_0)^2`` inside the distance of influence ``rho_0 = D_M`` or ``D_O``).
Clearances are floored at ``min_clearance_m`` in those two so the terms stay finite.

Every function here is compiled with ``error_model="numpy"``: a zero denominator gives inf or
NaN, as array code does, instead of raising, and without the raise path LLVM inlines these small
functions into their callers (a nested call otherwise costs about as much as the maths).
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np
from numba import njit
from numpy.typing import NDArray

from envs.geometry import wrapped_angle
from envs.sensing import aligned_entries

Information = tuple[float, float, float]
"""``(xx, xy, yy)`` of a symmetric 2x2 information matrix (m^-2)."""


@njit(cache=True, error_model="numpy")
def information_sum(
    observers_xy: NDArray[np.float64],
    mask: NDArray[np.bool_],
    target_x: float,
    target_y: float,
    coefficients: NDArray[np.float64],
) -> Information:  # pragma: no cover - compiled
    """The summed information of the masked observers ``(M, >= 2)`` of a target.

    The mates' share of the merged information does not depend on this robot's position, so
    a planner that moves only this robot computes it once per step and adds this robot's with
    :func:`merged_entries`.
    """
    xx = xy = yy = 0.0
    for j in range(observers_xy.shape[0]):
        if mask[j]:
            jxx, jxy, jyy = aligned_entries(
                target_x - observers_xy[j, 0], target_y - observers_xy[j, 1], coefficients, True
            )
            xx += jxx
            xy += jxy
            yy += jyy
    return xx, xy, yy


@njit(cache=True, error_model="numpy")
def merged_entries(
    dx: float, dy: float, mates_information: Information, coefficients: NDArray[np.float64]
) -> Information:  # pragma: no cover - compiled
    """The mates' information plus this robot's, which sees the target at ``(dx, dy)``:
    ``sum_i Sigma_i^-1``, the inverse of the merged covariance."""
    xx, xy, yy = aligned_entries(dx, dy, coefficients, True)
    return mates_information[0] + xx, mates_information[1] + xy, mates_information[2] + yy


@njit(cache=True, error_model="numpy")
def covariance_value(
    information: Information, single_robot_determinant: float
) -> float:  # pragma: no cover - compiled
    """C: det of the merged covariance over ``single_robot_determinant``, from the merged
    information (:func:`merged_entries`)."""
    xx, xy, yy = information
    # det(Sigma_merged) = 1 / det(sum of informations).
    return 1.0 / ((xx * yy - xy * xy) * single_robot_determinant)


@njit(cache=True, error_model="numpy")
def imbalance_value(information: Information) -> float:  # pragma: no cover - compiled
    """``|A|^2 / (T/2)^2`` of the merged information ``T/2 Id + [[Re A, Im A], [Im A, -Re A]]``:
    one minus the covariance efficiency of DESIGN.md section 6 (the expert's information
    balance, :mod:`controllers.nmpfc.cost`)."""
    xx, xy, yy = information
    return ((xx - yy) * (xx - yy) + 4.0 * xy * xy) / ((xx + yy) * (xx + yy))


@njit(cache=True, error_model="numpy")
def distance_value(dx: float, dy: float, desired_distance_m: float) -> float:  # pragma: no cover
    """D at one state, target at ``(dx, dy)`` from the robot."""
    return abs(desired_distance_m - math.sqrt(dx * dx + dy * dy))


@njit(cache=True, error_model="numpy")
def orientation_value(theta: float, dx: float, dy: float) -> float:  # pragma: no cover
    """Or at one state: heading ``theta``, target at ``(dx, dy)``."""
    return abs(wrapped_angle(theta - math.atan2(dy, dx)))


@njit(cache=True, error_model="numpy")
def position_geometry(
    dx: float, dy: float, target_vx: float, target_vy: float
) -> tuple[float, float, float]:  # pragma: no cover - compiled
    """What P reads of one state, target at ``(dx, dy)`` from the robot: the projection of
    ``(dx, dy)`` on the target's velocity, the distance and the target's speed."""
    speed = math.sqrt(target_vx * target_vx + target_vy * target_vy)
    distance = math.sqrt(dx * dx + dy * dy)
    return dx * target_vx + dy * target_vy, distance, speed


@njit(cache=True, error_model="numpy")
def position_value(
    dx: float,
    dy: float,
    target_vx: float,
    target_vy: float,
    position_coefficient: float,
    static_target_speed_mps: float,
) -> float:  # pragma: no cover - compiled
    """P at one state, target at ``(dx, dy)`` from the robot."""
    projection, distance, speed = position_geometry(dx, dy, target_vx, target_vy)
    if speed <= static_target_speed_mps:
        return 0.0
    return abs(position_coefficient + projection / max(distance * speed, 1e-12))


@njit(cache=True, error_model="numpy")
def avoidance_value(
    clearance: float, influence_m: float, form: int, min_clearance_m: float
) -> float:  # pragma: no cover - compiled
    """The penalty of one clearance; ``form`` indexes :data:`envs.cost.AVOIDANCE_FORMS`."""
    if form == 0:  # linear, eq. (5) / (6)
        return max(1.0 - clearance / influence_m, 0.0)
    if form == 1:  # inverse square, eq. (4)
        floored = max(clearance, min_clearance_m)
        return 1.0 / (floored * floored)
    if clearance <= influence_m:  # classic repulsive potential, eq. (2)
        floored = max(clearance, min_clearance_m)
        gap = 1.0 / floored - 1.0 / influence_m
        return 0.5 * gap * gap
    return 0.0


@njit(cache=True, error_model="numpy", inline="always")
def obstacle_value(cost: Any, clearance: float) -> float:  # pragma: no cover - compiled
    """The Ob term of one capsule's clearance: :func:`avoidance_value` at ``D_O``, plus where
    :attr:`envs.cost.CostParams.obstacle_barrier_m` is set the barrier ``(repulsion_boost - 1)
    max(barrier - c, 0) / D_O``, below which the linear Ob's slope is ``repulsion_boost`` times
    its own. ``cost`` is a :data:`envs.cost.COST_RECORD` entry."""
    value = avoidance_value(
        clearance, cost.obstacle_distance_m, cost.avoidance_form, cost.min_clearance_m
    )
    if cost.obstacle_barrier_m > 0.0:
        gap = max(cost.obstacle_barrier_m - clearance, 0.0)
        value += (cost.repulsion_boost - 1.0) * gap / cost.obstacle_distance_m
    return value


@njit(cache=True, error_model="numpy")
def target_clearance_value(
    dx: float, dy: float, robot_radius_m: float, influence_m: float
) -> float:  # pragma: no cover - compiled
    """The target's share of Ob, target at ``(dx, dy)`` from the robot: ``max(1 - c / D_T, 0)``
    with ``c`` the clearance from the robot's surface to the target's centre and ``D_T`` =
    ``influence_m`` (:attr:`envs.cost.CostParams.target_clearance_m`; 0: none)."""
    if influence_m <= 0.0:
        return 0.0
    clearance = math.sqrt(dx * dx + dy * dy) - robot_radius_m
    return max(1.0 - clearance / influence_m, 0.0)


@njit(cache=True, error_model="numpy")
def mate_clearance_value(dx: float, dy: float, robot_radius_m: float) -> float:  # pragma: no cover
    """Clearance between the surfaces of two robots ``(dx, dy)`` apart (m)."""
    return math.sqrt(dx * dx + dy * dy) - 2.0 * robot_radius_m


@njit(cache=True, error_model="numpy")
def effort_value(
    controls: NDArray[np.float64], previous_control: NDArray[np.float64]
) -> float:  # pragma: no cover - compiled
    """CE of one plan ``(Nc, 3)`` after ``previous_control`` ``(3,)``, in SI units."""
    total = 0.0
    for i in range(controls.shape[0]):
        for k in range(3):
            before = previous_control[k] if i == 0 else controls[i - 1, k]
            total += abs(controls[i, k] - before)
    return total


def mate_clearance(
    robot_xy: NDArray[np.float64], mates_xy: NDArray[np.float64], robot_radius_m: float
) -> NDArray[np.float64]:
    """Clearance ``(..., M)`` between this robot's surface and each mate's surface (m), for
    array callers (the potential field): :func:`mate_clearance_value` over leading axes, with
    the same operations in the same order."""
    delta = (
        np.asarray(mates_xy, dtype=np.float64)
        - np.asarray(robot_xy, dtype=np.float64)[..., None, :]
    )
    dx, dy = delta[..., 0], delta[..., 1]
    return np.asarray(np.sqrt(dx * dx + dy * dy) - 2.0 * float(robot_radius_m))
