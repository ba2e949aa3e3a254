"""The terms of the NMPFC cost, eq. (1) of the paper, as vectorised functions.

One implementation serves the environment's reward and ``infos["cost_<term>"]``, the NMPFC's
objective (summed over its prediction horizon) and the plots. Every function broadcasts over
leading axes, so the same code evaluates one state or a batch of candidates x horizon steps.
Each is a compiled gufunc over a compiled one-state form (``*_value``), which compiled callers
such as the NMPFC's objective kernel call directly.

Readings taken (DESIGN.md section 4):

===== =================================================== =====================================
key   term (unweighted)                                   note
===== =================================================== =====================================
C     det(Sigma_merged) / det(Sigma_one robot at D_val)   information-form fusion of all robots
D     abs(D_val - d)                                      absolute value: the paper's typo fixed
Or    abs(wrap(theta - bearing to target))                predicted heading vs predicted bearing
P     abs(P_val + p_hat . v_hat)                          zero when the target is (nearly) still
M     sum_j max(1 - c_j / D_M, 0)                         c_j: clearance between robot surfaces
Ob    sum_l max(1 - rho_l / D_O, 0)                       rho_l: clearance from robot surface
CE    sum_i abs(U_i - U_(i-1)), 1-norm                    U_(-1): the command applied last step
===== =================================================== =====================================

The avoidance terms M and Ob also come in the paper's other two forms for the ablation:
``inverse_square`` (eq. 4, ``(1 / c)^2``, generalised to any number of mates) and ``repulsive``
(eq. 2, ``0.5 (1 / c - 1 / rho_0)^2`` inside the distance of influence ``rho_0 = D_M`` or ``D_O``).
Clearances are floored at ``min_clearance_m`` in those two so the terms stay finite.

Protection zones (paper sections 4.1, 4.2): when a mate (or an obstacle) is inside its protection
clearance *now*, the attraction weights (C, D, Or, P) are multiplied by ``attraction_cut`` and the
repulsion weight (M, or Ob) by ``repulsion_boost``, for the whole horizon; they are restored as
soon as the zone is clear.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Literal, get_args

import numpy as np
from numba import guvectorize, njit
from numpy.typing import NDArray

from envs.geometry import (
    capsule_clearance,
    inverse_2x2,
    point_capsule_clearance,
    wrapped_angle,
)
from envs.sensing import NoiseModel, aligned_entries
from envs.validation import is_real_number

TERM_KEYS: tuple[str, ...] = ("C", "D", "Or", "P", "M", "Ob", "CE")
"""Cost term keys in the order of eq. (1): covariance, distance, orientation, position, mates,
obstacles, control effort."""

AvoidanceForm = Literal["linear", "inverse_square", "repulsive"]
AVOIDANCE_FORMS: tuple[AvoidanceForm, ...] = get_args(AvoidanceForm)


@dataclass(frozen=True, kw_only=True)
class CostParams:
    """Weights and distances of eq. (1); defaults are the paper's weights (section 5)."""

    weight_covariance: float = 505.0
    """lambda_a, covariance term weight."""
    weight_distance: float = 918.0
    """lambda_0, distance term weight (per metre)."""
    weight_orientation: float = 297.0
    """lambda_1, orientation term weight (per radian)."""
    weight_position: float = 510.0
    """lambda_2, position term weight."""
    weight_mates: float = 500.0
    """lambda_3, mate avoidance weight."""
    weight_obstacles: float = 500.0
    """lambda_4, obstacle avoidance weight."""
    weight_effort: float = 5.0
    """lambda_5, control effort weight (per unit of |Delta U|, SI units)."""
    desired_distance_m: float = 1.0
    """D_val: distance to keep from the target, centre to centre (m)."""
    position_coefficient: float = 0.0
    """P_val in [-1, 1]: the term is zero when ``p_hat . v_hat = -P_val``, ``p_hat`` pointing from
    the robot to the target. With 0 robots sit across the target's track; for two robots -0.7071
    (trailing at +-45 degrees, 90 degrees apart) agrees with the covariance term better, see the
    README's results."""
    mate_distance_m: float = 0.5
    """D_M: clearance between robot surfaces below which mates are penalised (m)."""
    obstacle_distance_m: float = 0.5
    """D_O: clearance from robot surface to obstacle below which it is penalised (m)."""
    avoidance_form: AvoidanceForm = "linear"
    """Form of the M and Ob terms: ``linear`` (eq. 5, 6), ``inverse_square`` (eq. 4) or
    ``repulsive`` (eq. 2)."""
    min_clearance_m: float = 0.02
    """Clearance floor for the inverse-square and repulsive forms (m)."""
    protection_zones: bool = True
    """Switch the weights when a mate or obstacle is inside its protection clearance."""
    mate_protection_m: float = 0.25
    """Clearance to a mate that triggers the mate protection zone (m)."""
    obstacle_protection_m: float = 0.2
    """Clearance to an obstacle that triggers the obstacle protection zone (m)."""
    attraction_cut: float = 0.1
    """Factor on C, D, Or, P weights inside a protection zone."""
    repulsion_boost: float = 10.0
    """Factor on the M (or Ob) weight inside its protection zone."""
    static_target_speed_mps: float = 0.15
    """Target speed below which the position term is zero (m/s)."""

    def __post_init__(self) -> None:
        for name in (
            "weight_covariance",
            "weight_distance",
            "weight_orientation",
            "weight_position",
            "weight_mates",
            "weight_obstacles",
            "weight_effort",
            "static_target_speed_mps",
        ):
            _require(self, name, lambda v: v >= 0, "non-negative")
        for name in (
            "desired_distance_m",
            "mate_distance_m",
            "obstacle_distance_m",
            "min_clearance_m",
            "attraction_cut",
            "repulsion_boost",
        ):
            _require(self, name, lambda v: v > 0, "positive")
        for name in ("mate_protection_m", "obstacle_protection_m"):
            _require(self, name, lambda v: v >= 0, "non-negative")
        _require(self, "position_coefficient", lambda v: -1.0 <= v <= 1.0, "in [-1, 1]")
        if self.avoidance_form not in AVOIDANCE_FORMS:
            raise ValueError(
                f"CostParams.avoidance_form must be one of {AVOIDANCE_FORMS}, "
                f"got {self.avoidance_form!r}"
            )

    @property
    def weights(self) -> NDArray[np.float64]:
        """Nominal weights in :data:`TERM_KEYS` order."""
        return np.array(
            [
                self.weight_covariance,
                self.weight_distance,
                self.weight_orientation,
                self.weight_position,
                self.weight_mates,
                self.weight_obstacles,
                self.weight_effort,
            ]
        )


def _require(owner: object, name: str, ok: object, what: str) -> None:
    value = getattr(owner, name)
    if not is_real_number(value) or not ok(value):  # type: ignore[operator]
        raise ValueError(f"{type(owner).__name__}.{name} must be {what}, got {value!r}")


def protection_weights(
    params: CostParams,
    mate_clearance_now: NDArray[np.float64],
    mate_mask: NDArray[np.bool_],
    obstacle_clearance_now: NDArray[np.float64],
    obstacle_mask: NDArray[np.bool_],
) -> NDArray[np.float64]:
    """Weights ``(..., 7)`` after the protection-zone switch, from clearances at the current time.

    Args:
        params: nominal weights and protection radii.
        mate_clearance_now: ``(..., M)`` clearance to each mate slot (m).
        mate_mask: ``(..., M)`` which mate slots are real.
        obstacle_clearance_now: ``(..., K)`` clearance to each obstacle slot (m).
        obstacle_mask: ``(..., K)`` which obstacle slots are real.
    """
    weights = params.weights
    batch = np.broadcast_shapes(mate_clearance_now.shape[:-1], obstacle_clearance_now.shape[:-1])
    if not params.protection_zones:
        return np.broadcast_to(weights, (*batch, 7)).copy()
    mate_in = np.any(mate_mask & (mate_clearance_now < params.mate_protection_m), axis=-1)
    obstacle_in = np.any(
        obstacle_mask & (obstacle_clearance_now < params.obstacle_protection_m), axis=-1
    )
    if not (np.any(mate_in) or np.any(obstacle_in)):
        return np.broadcast_to(weights, (*batch, 7)).copy()
    factors = np.ones((*batch, 7))
    factors[..., 0:4] = np.where(mate_in | obstacle_in, params.attraction_cut, 1.0)[..., None]
    factors[..., 4] = np.where(mate_in, params.repulsion_boost, 1.0)
    factors[..., 5] = np.where(obstacle_in, params.repulsion_boost, 1.0)
    return factors * weights


def merged_information(
    robot_xy: NDArray[np.float64],
    mates_xy: NDArray[np.float64],
    mate_mask: NDArray[np.bool_],
    target_xy: NDArray[np.float64],
    noise: NoiseModel,
) -> NDArray[np.float64]:
    """``sum_i Sigma_i^-1``: the information of all robots' predicted observations, ``(..., 2, 2)``.

    Args:
        robot_xy: ``(..., 2)`` this robot's position.
        mates_xy: ``(..., M, 2)`` mates' positions.
        mate_mask: ``(..., M)`` which mates take part.
        target_xy: ``(..., 2)`` the target position.
        noise: the camera noise model.
    """
    return _merged_information_kernel(
        np.asarray(robot_xy, dtype=np.float64),
        np.asarray(mates_xy, dtype=np.float64),
        np.asarray(mate_mask, dtype=np.bool_),
        np.asarray(target_xy, dtype=np.float64),
        noise.coefficients,
    )


# The compiled functions here use error_model="numpy": a zero denominator gives inf or NaN, as
# in the array code, instead of raising, and without the raise path LLVM inlines these small
# functions into their callers (a nested call otherwise costs about as much as the maths).
@njit(cache=True, error_model="numpy")
def information_sum(
    observers_xy: NDArray[np.float64],
    mask: NDArray[np.bool_],
    target_x: float,
    target_y: float,
    coefficients: NDArray[np.float64],
) -> tuple[float, float, float]:  # pragma: no cover - compiled
    """``(xx, xy, yy)`` of the summed information of the masked observers ``(M, 2)``, for
    compiled callers.

    The mates' share of :func:`merged_information` does not depend on this robot's position, so
    a planner that moves only this robot computes it once per step and passes it to
    :func:`covariance_value`.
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
def _merged_entries(
    dx: float,
    dy: float,
    mates_information: tuple[float, float, float],
    coefficients: NDArray[np.float64],
) -> tuple[float, float, float]:  # pragma: no cover - compiled
    """``(xx, xy, yy)`` of the mates' information plus this robot's, which sees the target at
    ``(dx, dy)``."""
    xx, xy, yy = aligned_entries(dx, dy, coefficients, True)
    return mates_information[0] + xx, mates_information[1] + xy, mates_information[2] + yy


@guvectorize(
    ["void(float64[:], float64[:, :], boolean[:], float64[:], float64[:], float64[:, :])"],
    "(two),(m,two),(m),(two),(four)->(two,two)",
    nopython=True,
    cache=True,
)
def _merged_information_kernel(
    robot_xy: NDArray[np.float64],
    mates_xy: NDArray[np.float64],
    mate_mask: NDArray[np.bool_],
    target_xy: NDArray[np.float64],
    coefficients: NDArray[np.float64],
    out: NDArray[np.float64],
) -> None:  # pragma: no cover - compiled
    mates = information_sum(mates_xy, mate_mask, target_xy[0], target_xy[1], coefficients)
    xx, xy, yy = _merged_entries(
        target_xy[0] - robot_xy[0], target_xy[1] - robot_xy[1], mates, coefficients
    )
    out[0, 0] = xx
    out[0, 1] = xy
    out[1, 0] = xy
    out[1, 1] = yy


def merged_covariance(
    robot_xy: NDArray[np.float64],
    mates_xy: NDArray[np.float64],
    mate_mask: NDArray[np.bool_],
    target_xy: NDArray[np.float64],
    noise: NoiseModel,
) -> NDArray[np.float64]:
    """Information-form fusion ``(sum_i Sigma_i^-1)^-1`` of predicted observation covariances (m^2).

    Arguments as :func:`merged_information`.
    """
    return inverse_2x2(merged_information(robot_xy, mates_xy, mate_mask, target_xy, noise))


def covariance_term(
    robot_xy: NDArray[np.float64],
    mates_xy: NDArray[np.float64],
    mate_mask: NDArray[np.bool_],
    target_xy: NDArray[np.float64],
    noise: NoiseModel,
    params: CostParams,
) -> NDArray[np.float64]:
    """C: det of the merged covariance over the det of one robot alone at ``D_val``."""
    return _covariance_kernel(
        np.asarray(robot_xy, dtype=np.float64),
        np.asarray(mates_xy, dtype=np.float64),
        np.asarray(mate_mask, dtype=np.bool_),
        np.asarray(target_xy, dtype=np.float64),
        noise.coefficients,
        noise.single_robot_determinant(params.desired_distance_m),
    )


@njit(cache=True, error_model="numpy")
def covariance_value(
    dx: float,
    dy: float,
    mates_information: tuple[float, float, float],
    coefficients: NDArray[np.float64],
    single_robot_determinant: float,
) -> float:  # pragma: no cover - compiled
    """C at one state, for compiled callers.

    Args:
        dx: target x minus robot x (m).
        dy: target y minus robot y (m).
        mates_information: ``(xx, xy, yy)`` of the mates, from :func:`information_sum`.
        coefficients: :attr:`NoiseModel.coefficients`.
        single_robot_determinant: :meth:`NoiseModel.single_robot_determinant` at ``D_val``.
    """
    xx, xy, yy = _merged_entries(dx, dy, mates_information, coefficients)
    # det(Sigma_merged) = 1 / det(sum of informations).
    return 1.0 / ((xx * yy - xy * xy) * single_robot_determinant)


@guvectorize(
    ["void(float64[:], float64[:, :], boolean[:], float64[:], float64[:], float64, float64[:])"],
    "(two),(m,two),(m),(two),(four),()->()",
    nopython=True,
    cache=True,
)
def _covariance_kernel(
    robot_xy: NDArray[np.float64],
    mates_xy: NDArray[np.float64],
    mate_mask: NDArray[np.bool_],
    target_xy: NDArray[np.float64],
    coefficients: NDArray[np.float64],
    single_robot_determinant: float,
    out: NDArray[np.float64],
) -> None:  # pragma: no cover - compiled
    out[0] = covariance_value(
        target_xy[0] - robot_xy[0],
        target_xy[1] - robot_xy[1],
        information_sum(mates_xy, mate_mask, target_xy[0], target_xy[1], coefficients),
        coefficients,
        single_robot_determinant,
    )


def distance_term(
    robot_xy: NDArray[np.float64], target_xy: NDArray[np.float64], params: CostParams
) -> NDArray[np.float64]:
    """D: ``abs(D_val - ||target - robot||)``."""
    return _distance_kernel(robot_xy, target_xy, params.desired_distance_m)


@njit(cache=True, error_model="numpy")
def distance_value(dx: float, dy: float, desired_distance_m: float) -> float:  # pragma: no cover
    """D at one state, target at ``(dx, dy)`` from the robot, for compiled callers."""
    return abs(desired_distance_m - math.sqrt(dx * dx + dy * dy))


@guvectorize(
    ["void(float64[:], float64[:], float64, float64[:])"],
    "(two),(two),()->()",
    nopython=True,
    cache=True,
)
def _distance_kernel(
    robot_xy: NDArray[np.float64],
    target_xy: NDArray[np.float64],
    desired_distance_m: float,
    out: NDArray[np.float64],
) -> None:  # pragma: no cover - compiled
    out[0] = distance_value(
        target_xy[0] - robot_xy[0], target_xy[1] - robot_xy[1], desired_distance_m
    )


def orientation_term(
    robot_xy: NDArray[np.float64], robot_theta: NDArray[np.float64], target_xy: NDArray[np.float64]
) -> NDArray[np.float64]:
    """Or: absolute wrapped angle between the heading and the bearing to the target (rad)."""
    return _orientation_kernel(robot_xy, robot_theta, target_xy)


@njit(cache=True, error_model="numpy")
def orientation_value(theta: float, dx: float, dy: float) -> float:  # pragma: no cover
    """Or at one state: heading ``theta``, target at ``(dx, dy)``, for compiled callers."""
    return abs(wrapped_angle(theta - math.atan2(dy, dx)))


@guvectorize(
    ["void(float64[:], float64, float64[:], float64[:])"],
    "(two),(),(two)->()",
    nopython=True,
    cache=True,
)
def _orientation_kernel(
    robot_xy: NDArray[np.float64],
    robot_theta: float,
    target_xy: NDArray[np.float64],
    out: NDArray[np.float64],
) -> None:  # pragma: no cover - compiled
    out[0] = orientation_value(robot_theta, target_xy[0] - robot_xy[0], target_xy[1] - robot_xy[1])


def position_term(
    robot_xy: NDArray[np.float64],
    target_xy: NDArray[np.float64],
    target_velocity: NDArray[np.float64],
    params: CostParams,
) -> NDArray[np.float64]:
    """P: ``abs(P_val + p_hat . v_hat)``; zero while the target is slower than the threshold."""
    return _position_kernel(
        robot_xy,
        target_xy,
        target_velocity,
        params.position_coefficient,
        params.static_target_speed_mps,
    )


@njit(cache=True, error_model="numpy")
def position_value(
    dx: float,
    dy: float,
    target_vx: float,
    target_vy: float,
    position_coefficient: float,
    static_target_speed_mps: float,
) -> float:  # pragma: no cover - compiled
    """P at one state, target at ``(dx, dy)`` from the robot, for compiled callers."""
    speed = math.sqrt(target_vx * target_vx + target_vy * target_vy)
    if speed <= static_target_speed_mps:
        return 0.0
    distance = math.sqrt(dx * dx + dy * dy)
    cosine = (dx * target_vx + dy * target_vy) / max(distance * speed, 1e-12)
    return abs(position_coefficient + cosine)


@guvectorize(
    ["void(float64[:], float64[:], float64[:], float64, float64, float64[:])"],
    "(two),(two),(two),(),()->()",
    nopython=True,
    cache=True,
)
def _position_kernel(
    robot_xy: NDArray[np.float64],
    target_xy: NDArray[np.float64],
    target_velocity: NDArray[np.float64],
    position_coefficient: float,
    static_target_speed_mps: float,
    out: NDArray[np.float64],
) -> None:  # pragma: no cover - compiled
    out[0] = position_value(
        target_xy[0] - robot_xy[0],
        target_xy[1] - robot_xy[1],
        target_velocity[0],
        target_velocity[1],
        position_coefficient,
        static_target_speed_mps,
    )


def avoidance_penalty(
    clearance: NDArray[np.float64],
    mask: NDArray[np.bool_],
    influence_m: float,
    params: CostParams,
) -> NDArray[np.float64]:
    """Sum over the last axis of the avoidance penalty in ``params.avoidance_form``.

    Args:
        clearance: ``(..., K)`` surface-to-surface clearances (m).
        mask: ``(..., K)`` which entries are real.
        influence_m: ``D_M`` or ``D_O``: the clearance where the penalty starts (m).
        params: selects the form and the clearance floor.
    """
    return _avoidance_kernel(
        np.asarray(clearance, dtype=np.float64),
        np.asarray(mask, dtype=np.bool_),
        float(influence_m),
        avoidance_form_index(params),
        float(params.min_clearance_m),
    )


def avoidance_form_index(params: CostParams) -> int:
    """``params.avoidance_form`` as the integer :func:`avoidance_value` takes."""
    return AVOIDANCE_FORMS.index(params.avoidance_form)


@njit(cache=True, error_model="numpy")
def avoidance_value(
    clearance: float, influence_m: float, form: int, min_clearance_m: float
) -> float:  # pragma: no cover - compiled
    """The penalty of one clearance, for compiled callers; ``form`` from
    :func:`avoidance_form_index`."""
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


@guvectorize(
    ["void(float64[:], boolean[:], float64, int64, float64, float64[:])"],
    "(k),(k),(),(),()->()",
    nopython=True,
    cache=True,
)
def _avoidance_kernel(
    clearance: NDArray[np.float64],
    mask: NDArray[np.bool_],
    influence_m: float,
    form: int,
    min_clearance_m: float,
    out: NDArray[np.float64],
) -> None:  # pragma: no cover - compiled
    total = 0.0
    for k in range(clearance.shape[0]):
        if mask[k]:
            total += avoidance_value(clearance[k], influence_m, form, min_clearance_m)
    out[0] = total


def mate_clearance(
    robot_xy: NDArray[np.float64], mates_xy: NDArray[np.float64], robot_radius_m: float
) -> NDArray[np.float64]:
    """Clearance ``(..., M)`` between this robot's surface and each mate's surface (m)."""
    return _mate_clearance_kernel(robot_xy, mates_xy, float(robot_radius_m))


@njit(cache=True, error_model="numpy")
def mate_clearance_value(dx: float, dy: float, robot_radius_m: float) -> float:  # pragma: no cover
    """Clearance to one mate at ``(dx, dy)`` from the robot, for compiled callers."""
    return math.sqrt(dx * dx + dy * dy) - 2.0 * robot_radius_m


@guvectorize(
    ["void(float64[:], float64[:, :], float64, float64[:])"],
    "(two),(m,two),()->(m)",
    nopython=True,
    cache=True,
)
def _mate_clearance_kernel(
    robot_xy: NDArray[np.float64],
    mates_xy: NDArray[np.float64],
    robot_radius_m: float,
    out: NDArray[np.float64],
) -> None:  # pragma: no cover - compiled
    for j in range(mates_xy.shape[0]):
        out[j] = mate_clearance_value(
            mates_xy[j, 0] - robot_xy[0], mates_xy[j, 1] - robot_xy[1], robot_radius_m
        )


def mate_term(
    robot_xy: NDArray[np.float64],
    mates_xy: NDArray[np.float64],
    mate_mask: NDArray[np.bool_],
    robot_radius_m: float,
    params: CostParams,
) -> NDArray[np.float64]:
    """M: mate avoidance, eq. (5) by default."""
    clearance = mate_clearance(robot_xy, mates_xy, robot_radius_m)
    return avoidance_penalty(clearance, mate_mask, params.mate_distance_m, params)


def obstacle_term(
    robot_xy: NDArray[np.float64],
    capsules: NDArray[np.float64],
    capsule_mask: NDArray[np.bool_],
    robot_radius_m: float,
    params: CostParams,
) -> NDArray[np.float64]:
    """Ob: obstacle avoidance, eq. (6) by default, on the clearance rho of eq. (3)."""
    clearance = capsule_clearance(robot_xy, capsules, robot_radius_m)
    return avoidance_penalty(clearance, capsule_mask, params.obstacle_distance_m, params)


def effort_term(
    controls: NDArray[np.float64], previous_control: NDArray[np.float64]
) -> NDArray[np.float64]:
    """CE: ``sum_i |U_i - U_(i-1)|_1`` over the control horizon, in SI units.

    Args:
        controls: ``(..., Nc, 3)`` planned robot-frame commands.
        previous_control: ``(..., 3)`` the command applied at the previous step.
    """
    return _effort_kernel(controls, previous_control)


@njit(cache=True, error_model="numpy")
def effort_value(
    controls: NDArray[np.float64], previous_control: NDArray[np.float64]
) -> float:  # pragma: no cover - compiled
    """CE of one plan ``(Nc, 3)`` after ``previous_control`` ``(3,)``, for compiled callers."""
    total = 0.0
    for i in range(controls.shape[0]):
        for k in range(3):
            before = previous_control[k] if i == 0 else controls[i - 1, k]
            total += abs(controls[i, k] - before)
    return total


@guvectorize(
    ["void(float64[:, :], float64[:], float64[:])"],
    "(nc,three),(three)->()",
    nopython=True,
    cache=True,
)
def _effort_kernel(
    controls: NDArray[np.float64],
    previous_control: NDArray[np.float64],
    out: NDArray[np.float64],
) -> None:  # pragma: no cover - compiled
    out[0] = effort_value(controls, previous_control)


def stage_terms(
    *,
    robot_xy: NDArray[np.float64],
    robot_theta: NDArray[np.float64],
    mates_xy: NDArray[np.float64],
    mate_mask: NDArray[np.bool_],
    target_xy: NDArray[np.float64],
    target_velocity: NDArray[np.float64],
    capsules: NDArray[np.float64],
    capsule_mask: NDArray[np.bool_],
    robot_radius_m: float,
    noise: NoiseModel,
    params: CostParams,
) -> dict[str, NDArray[np.float64]]:
    """The six state terms (C, D, Or, P, M, Ob), unweighted, at one or many states."""
    return {
        "C": covariance_term(robot_xy, mates_xy, mate_mask, target_xy, noise, params),
        "D": distance_term(robot_xy, target_xy, params),
        "Or": orientation_term(robot_xy, robot_theta, target_xy),
        "P": position_term(robot_xy, target_xy, target_velocity, params),
        "M": mate_term(robot_xy, mates_xy, mate_mask, robot_radius_m, params),
        "Ob": obstacle_term(robot_xy, capsules, capsule_mask, robot_radius_m, params),
    }


def team_constants(params: CostParams, noise: NoiseModel) -> NDArray[np.float64]:
    """The numbers :func:`team_weighted_terms` takes, packed once per env.

    ``[weights (7), D_val, P_val, static speed, D_M, D_O, min clearance, protection zones (0/1),
    mate protection, obstacle protection, attraction cut, repulsion boost, avoidance form,
    single-robot determinant at D_val, noise coefficients (4)]``.
    """
    return np.concatenate(
        [
            params.weights,
            [
                params.desired_distance_m,
                params.position_coefficient,
                params.static_target_speed_mps,
                params.mate_distance_m,
                params.obstacle_distance_m,
                params.min_clearance_m,
                float(params.protection_zones),
                params.mate_protection_m,
                params.obstacle_protection_m,
                params.attraction_cut,
                params.repulsion_boost,
                float(avoidance_form_index(params)),
                noise.single_robot_determinant(params.desired_distance_m),
            ],
            noise.coefficients,
        ]
    ).astype(np.float64)


@njit(cache=True, error_model="numpy")
def team_weighted_terms(
    robot_pose: NDArray[np.float64],
    target_xy: NDArray[np.float64],
    target_velocity: NDArray[np.float64],
    capsules: NDArray[np.float64],
    command: NDArray[np.float64],
    previous_command: NDArray[np.float64],
    robot_radius_m: float,
    constants: NDArray[np.float64],
    terms: NDArray[np.float64],
    capsule_clearance_now: NDArray[np.float64],
    target_distance_m: NDArray[np.float64],
) -> float:  # pragma: no cover - compiled
    """Weighted stage-cost terms of every robot of a team at the true state, in one call.

    The environment's reward: the same ``*_value`` functions as the term-by-term gufuncs, every
    robot taking part in every mate slot, the protection-zone weights switched per robot.

    Args:
        robot_pose: ``(N, 3)`` x, y, theta of every robot.
        target_xy: ``(2,)`` target position.
        target_velocity: ``(2,)`` target velocity.
        capsules: ``(K, 5)`` obstacle capsules.
        command: ``(N, 3)`` command applied this step (SI units).
        previous_command: ``(N, 3)`` command applied the step before.
        robot_radius_m: robot radius (m).
        constants: :func:`team_constants`.
        terms: ``(N, 7)`` output, weighted terms in :data:`TERM_KEYS` order.
        capsule_clearance_now: ``(N, K)`` output, clearance from each robot to each capsule (m).
        target_distance_m: ``(N,)`` output, distance from each robot to the target (m), by
            ``hypot`` as ``np.hypot`` computes it.

    Returns:
        The C term (unweighted): the same for the whole team.
    """
    n = robot_pose.shape[0]
    weights = constants[0:7]
    desired_distance_m, position_coefficient = constants[7], constants[8]
    static_target_speed_mps = constants[9]
    mate_distance_m, obstacle_distance_m = constants[10], constants[11]
    min_clearance_m = constants[12]
    protection_zones = constants[13] != 0.0
    mate_protection_m, obstacle_protection_m = constants[14], constants[15]
    attraction_cut, repulsion_boost = constants[16], constants[17]
    form = int(constants[18])
    single_robot_determinant = constants[19]
    coefficients = constants[20:24]
    tx, ty = target_xy[0], target_xy[1]
    # With every robot taking part the merged covariance is the same for the whole team.
    team_mask = np.ones(n - 1, dtype=np.bool_)
    team_c = covariance_value(
        tx - robot_pose[0, 0],
        ty - robot_pose[0, 1],
        information_sum(robot_pose[1:, 0:2], team_mask, tx, ty, coefficients),
        coefficients,
        single_robot_determinant,
    )
    for i in range(n):
        x, y = robot_pose[i, 0], robot_pose[i, 1]
        dx, dy = tx - x, ty - y
        target_distance_m[i] = math.hypot(dx, dy)
        mates = 0.0
        mate_in = False
        for j in range(n):
            if j != i:
                clearance = mate_clearance_value(
                    robot_pose[j, 0] - x, robot_pose[j, 1] - y, robot_radius_m
                )
                mates += avoidance_value(clearance, mate_distance_m, form, min_clearance_m)
                mate_in = mate_in or clearance < mate_protection_m
        obstacles = 0.0
        obstacle_in = False
        for k in range(capsules.shape[0]):
            clearance = point_capsule_clearance(x, y, capsules[k], robot_radius_m)
            capsule_clearance_now[i, k] = clearance
            obstacles += avoidance_value(clearance, obstacle_distance_m, form, min_clearance_m)
            obstacle_in = obstacle_in or clearance < obstacle_protection_m
        terms[i, 0] = team_c
        terms[i, 1] = distance_value(dx, dy, desired_distance_m)
        terms[i, 2] = orientation_value(robot_pose[i, 2], dx, dy)
        terms[i, 3] = position_value(
            dx,
            dy,
            target_velocity[0],
            target_velocity[1],
            position_coefficient,
            static_target_speed_mps,
        )
        terms[i, 4] = mates
        terms[i, 5] = obstacles
        terms[i, 6] = effort_value(command[i : i + 1], previous_command[i])
        attraction = repulsion_mates = repulsion_obstacles = 1.0
        if protection_zones:
            if mate_in or obstacle_in:
                attraction = attraction_cut
            if mate_in:
                repulsion_mates = repulsion_boost
            if obstacle_in:
                repulsion_obstacles = repulsion_boost
        # A factor of 1.0 leaves a weight as it is, so this equals the nominal weights where no
        # zone is entered, as protection_weights does.
        for t in range(4):
            terms[i, t] *= attraction * weights[t]
        terms[i, 4] *= repulsion_mates * weights[4]
        terms[i, 5] *= repulsion_obstacles * weights[5]
        terms[i, 6] *= 1.0 * weights[6]
    return team_c
