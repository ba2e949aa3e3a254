"""The NMPFC objective, eq. (1) of the paper, over the prediction and control horizons.

``J = sum_{i=N1..Np} sum_term w_term * term(k + i) + w_CE * CE(U(k) .. U(k + Nc - 1))``

with every term computed by :mod:`envs.cost_terms` (the same code as the environment's reward)
and the weights ``w`` switched by the protection zones from the clearances *now*
(:func:`envs.cost_terms.protection_weights`). Evaluation is batched over ``B`` robots and ``C``
candidate control sequences per robot in one compiled kernel that calls the terms' compiled
forms (``envs.cost_terms.*_value``) state by state, so no temporaries are built per term. What
does not depend on the candidate, the mates' share of the merged information, is summed once
per robot and step.

Information balance (choice, the expert's addition, ``information_balance`` = kappa): the C term
is ``lambda_a (C + kappa I)`` with ``I = |A|^2 / (T/2)^2`` of the merged information
``T/2 Id + [[Re A, Im A], [Im A, -Re A]]``, i.e. one minus the covariance efficiency of
DESIGN.md section 6 wherever the layout can balance. det alone shrinks as the robots close in
on the target, and for three or more robots its slope along the ring is small next to the
other terms; ``I`` does not depend on the team's scale and is zero on every layout of best
information, so it pulls the spread without pulling the robots into the target.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from functools import cached_property
from typing import Any, NamedTuple

import numpy as np
from numba import njit
from numpy.typing import NDArray

from controllers.nmpfc.model import Scene
from controllers.planning import STATUS_OK as PLAN_OK
from controllers.planning import field_value
from envs.cost_terms import (
    TERM_KEYS,
    CostParams,
    avoidance_form_index,
    avoidance_value,
    covariance_value,
    distance_value,
    effort_term,
    effort_value,
    information_sum,
    mate_clearance,
    mate_clearance_value,
    orientation_value,
    position_value,
    protection_weights,
)
from envs.geometry import point_capsule_clearance
from envs.sensing import NoiseModel, aligned_entries

STATE_KEYS: tuple[str, ...] = TERM_KEYS[:6]
"""The terms summed over the prediction horizon; the last key, CE, is summed over Nc."""
INFORMATION_KEY = "I"
""":meth:`Objective.stage_terms` key of the information balance, weighted as part of C."""


class StageInputs(NamedTuple):
    """What the compiled stage terms read, for robot ``b`` at step ``i`` (see :class:`Scene`)."""

    target_xy: NDArray[np.float64]
    """``(B, Np, 2)`` predicted target (m)."""
    target_velocity: NDArray[np.float64]
    """``(B, 2)`` target velocity (m/s)."""
    blocked: NDArray[np.bool_]
    """``(B,)`` whether the distance term follows a detour."""
    attraction_anchor: NDArray[np.float64]
    """``(B, Np, 2)`` the detour point where blocked, else the target (m)."""
    detour_remaining_m: NDArray[np.float64]
    """``(B, Np)`` path length left after the detour point (m)."""
    field_values: NDArray[np.float64]
    """``(B, NY, NX)`` distance fields to the ring (m)."""
    field_sees: NDArray[np.bool_]
    """``(B, NY, NX)`` field nodes in sight of the target."""
    field_origin: NDArray[np.float64]
    """``(B, 2)`` field node ``(0, 0)`` (m)."""
    field_shape: NDArray[np.int64]
    """``(B, 2)`` field nodes along x and y."""
    field_status: NDArray[np.int64]
    """``(B,)`` plan status; the field is read where it is ``ok``."""
    mates_xy: NDArray[np.float64]
    """``(B, Np, M, 2)`` predicted mates (m)."""
    mate_mask: NDArray[np.bool_]
    """``(B, M)`` real mate slots."""
    capsules: NDArray[np.float64]
    """``(B, K, 5)`` obstacles (m)."""
    capsule_mask: NDArray[np.bool_]
    """``(B, K)`` real obstacle slots."""
    noise_coefficients: NDArray[np.float64]
    """:attr:`NoiseModel.coefficients`."""
    single_robot_determinant: float
    """Normaliser of C: one robot's covariance determinant at ``D_val``."""
    # The CostParams fields the terms read (avoidance_form as avoidance_form_index gives it) and
    # the robot radius.
    desired_distance_m: float
    position_coefficient: float
    static_target_speed_mps: float
    mate_distance_m: float
    obstacle_distance_m: float
    avoidance_form: int
    min_clearance_m: float
    robot_radius_m: float
    field_resolution_m: float
    information_balance: float


@dataclass(frozen=True)
class Objective:
    """Eq. (1) for one robot's view of the formation."""

    params: CostParams
    """Weights, distances and protection zones."""
    noise: NoiseModel
    """Camera noise model behind the covariance term."""
    robot_radius_m: float
    """Robot radius: clearances are measured from the robot's surface (m)."""
    prediction_start: int
    """N1: the first predicted step summed (1-based)."""
    field_resolution_m: float = 0.1
    """Grid spacing of the scenes' distance fields (m)."""
    information_balance: float = 0.0
    """kappa: weight of the information balance ``I`` relative to C (see the module)."""

    def weights(
        self, scene: Scene, obstacle_clearance_now: NDArray[np.float64]
    ) -> NDArray[np.float64]:
        """``(B, 7)`` weights in :data:`TERM_KEYS` order after the protection-zone switch."""
        mates_now = mate_clearance(np.zeros((scene.size, 2)), scene.mates_now, self.robot_radius_m)
        return protection_weights(
            self.params, mates_now, scene.mate_mask, obstacle_clearance_now, scene.capsule_mask
        )

    def relevant_obstacles(
        self, obstacle_clearance_now: NDArray[np.float64], reach_m: NDArray[np.float64]
    ) -> NDArray[np.bool_]:
        """``(B, K)`` obstacles whose term can be non-zero somewhere within ``reach_m`` ``(B,)``.

        Clearance is 1-Lipschitz in the robot's position, and the linear and repulsive forms are
        exactly zero beyond ``D_O``, so an obstacle farther than ``D_O + reach`` adds nothing for
        any controls; dropping it only saves work. The inverse-square form never vanishes.
        """
        if self.params.avoidance_form == "inverse_square":
            return np.ones_like(obstacle_clearance_now, dtype=bool)
        return obstacle_clearance_now - reach_m[:, None] <= self.params.obstacle_distance_m

    @cached_property
    def _constants(self) -> tuple[NDArray[np.float64] | float | int, ...]:
        """The scalar fields of :class:`StageInputs`, which do not change between scenes."""
        params = self.params
        return (
            self.noise.coefficients,
            self.noise.single_robot_determinant(params.desired_distance_m),
            params.desired_distance_m,
            params.position_coefficient,
            params.static_target_speed_mps,
            params.mate_distance_m,
            params.obstacle_distance_m,
            avoidance_form_index(params),
            params.min_clearance_m,
            self.robot_radius_m,
            self.field_resolution_m,
            self.information_balance,
        )

    def stage_inputs(self, scene: Scene) -> StageInputs:
        """What the compiled kernels read about ``scene``."""
        return StageInputs(
            scene.target_xy,
            scene.target_velocity,
            scene.blocked,
            scene.attraction_anchor,
            scene.detour_remaining_m,
            scene.field_values,
            scene.field_sees,
            scene.field_origin,
            scene.field_shape,
            scene.field_status,
            scene.mates_xy,
            scene.mate_mask,
            scene.capsules,
            scene.capsule_mask,
            *self._constants,  # type: ignore[arg-type]
        )

    def stage_terms(
        self, scene: Scene, poses: NDArray[np.float64]
    ) -> dict[str, NDArray[np.float64]]:
        """Unweighted state terms ``(B, C, n)`` at the summed steps ``N1..Np``: those of
        :data:`STATE_KEYS` and the information balance (:data:`INFORMATION_KEY`).

        Args:
            scene: the decoded observations.
            poses: ``(B, C, Np, 3)`` predicted robot poses from the predictor.
        """
        first = self.prediction_start - 1
        b, c, n = poses.shape[0], poses.shape[1], poses.shape[2] - first
        keys = (*STATE_KEYS, INFORMATION_KEY)
        terms = np.empty((b, c, n, len(keys)))
        _stage_terms_kernel(poses, first, terms, *self.stage_inputs(scene))
        return {key: terms[..., k] for k, key in enumerate(keys)}

    def effort(self, scene: Scene, controls: NDArray[np.float64]) -> NDArray[np.float64]:
        """Unweighted CE ``(B, C)`` of controls ``(B, C, Nc, 3)``."""
        return effort_term(controls, scene.previous_command[:, None, :])

    def evaluate(
        self,
        scene: Scene,
        weights: NDArray[np.float64],
        poses: NDArray[np.float64],
        controls: NDArray[np.float64],
    ) -> NDArray[np.float64]:
        """Total cost ``(B, C)`` of candidate controls ``(B, C, Nc, 3)`` and their poses.

        Args:
            scene: the decoded observations.
            weights: ``(B, 7)`` from :meth:`weights`.
            poses: ``(B, C, Np, 3)`` predicted robot poses.
            controls: ``(B, C, Nc, 3)`` the candidate controls (physical units).
        """
        out = np.empty(poses.shape[:2])
        _total_cost_kernel(
            poses,
            controls,
            weights,
            scene.previous_command,
            self.prediction_start - 1,
            out,
            *self.stage_inputs(scene),
        )
        return out


# error_model="numpy" as in envs.cost_terms; the helpers are inlined by numba, since a call
# would copy the large StageInputs tuple for every state.
@njit(cache=True, error_model="numpy", inline="always")
def _stage_values(
    b: int,
    i: int,
    x: float,
    y: float,
    theta: float,
    mates_information: tuple[float, float, float],
    stage: StageInputs,
) -> tuple[float, float, float, float, float, float, float]:  # pragma: no cover - compiled
    """C, D, Or, P, M, Ob and I of robot ``b`` at pose ``(x, y, theta)`` at step ``i``, given
    the mates' information then (:func:`_mates_information`)."""
    dx, dy = stage.target_xy[b, i, 0] - x, stage.target_xy[b, i, 1] - y
    covariance = covariance_value(
        dx, dy, mates_information, stage.noise_coefficients, stage.single_robot_determinant
    )
    own_xx, own_xy, own_yy = aligned_entries(dx, dy, stage.noise_coefficients, True)
    xx, xy, yy = (
        mates_information[0] + own_xx,
        mates_information[1] + own_xy,
        mates_information[2] + own_yy,
    )
    imbalance = ((xx - yy) * (xx - yy) + 4.0 * xy * xy) / ((xx + yy) * (xx + yy))

    if stage.field_status[b] == PLAN_OK:
        # The geodesic distance term, read from the robot's field (controllers.planning).
        distance = field_value(
            stage.field_values[b],
            stage.field_sees[b],
            stage.field_origin[b, 0],
            stage.field_origin[b, 1],
            stage.field_shape[b, 0],
            stage.field_shape[b, 1],
            stage.field_resolution_m,
            x,
            y,
            stage.target_xy[b, i, 0],
            stage.target_xy[b, i, 1],
            stage.desired_distance_m,
        )
    else:
        # Where the way is blocked (see controllers.nmpfc.model) the path runs through the
        # detour point g: the point on the ray from the robot through g at distance
        # |g - x| + |target - g| stands for the target, so distance_value measures
        # abs(D_val - path length).
        point_x, point_y = stage.attraction_anchor[b, i, 0], stage.attraction_anchor[b, i, 1]
        if stage.blocked[b]:
            away_x, away_y = point_x - x, point_y - y
            scale = stage.detour_remaining_m[b, i] / max(math.hypot(away_x, away_y), 1e-9)
            point_x, point_y = point_x + away_x * scale, point_y + away_y * scale
        distance = distance_value(point_x - x, point_y - y, stage.desired_distance_m)

    orientation = orientation_value(theta, dx, dy)
    position = position_value(
        dx,
        dy,
        stage.target_velocity[b, 0],
        stage.target_velocity[b, 1],
        stage.position_coefficient,
        stage.static_target_speed_mps,
    )

    mates = 0.0
    for j in range(stage.mate_mask.shape[1]):
        if stage.mate_mask[b, j]:
            clearance = mate_clearance_value(
                stage.mates_xy[b, i, j, 0] - x, stage.mates_xy[b, i, j, 1] - y, stage.robot_radius_m
            )
            mates += avoidance_value(
                clearance, stage.mate_distance_m, stage.avoidance_form, stage.min_clearance_m
            )
    obstacles = 0.0
    for k in range(stage.capsule_mask.shape[1]):
        if stage.capsule_mask[b, k]:
            clearance = point_capsule_clearance(x, y, stage.capsules[b, k], stage.robot_radius_m)
            obstacles += avoidance_value(
                clearance, stage.obstacle_distance_m, stage.avoidance_form, stage.min_clearance_m
            )
    return covariance, distance, orientation, position, mates, obstacles, imbalance


@njit(cache=True, error_model="numpy", inline="always")
def _mates_information(
    b: int, stage: StageInputs, out: NDArray[np.float64]
) -> None:  # pragma: no cover - compiled
    """The mates' summed information ``(xx, xy, yy)`` at each step into ``out`` ``(Np, 3)``."""
    for i in range(out.shape[0]):
        out[i, 0], out[i, 1], out[i, 2] = information_sum(
            stage.mates_xy[b, i],
            stage.mate_mask[b],
            stage.target_xy[b, i, 0],
            stage.target_xy[b, i, 1],
            stage.noise_coefficients,
        )


# The kernels take the StageInputs fields as separate arguments and rebuild the tuple inside:
# numba types a NamedTuple argument field by field in Python on every call, arrays in C.


@njit(cache=True, error_model="numpy")
def _stage_terms_kernel(
    poses: NDArray[np.float64], first: int, out: NDArray[np.float64], *fields: Any
) -> None:  # pragma: no cover - compiled
    stage = StageInputs(*fields)
    information = np.empty((poses.shape[2], 3))
    for b in range(poses.shape[0]):
        _mates_information(b, stage, information)
        for c in range(poses.shape[1]):
            for i in range(first, poses.shape[2]):
                mates = (information[i, 0], information[i, 1], information[i, 2])
                x, y, theta = poses[b, c, i, 0], poses[b, c, i, 1], poses[b, c, i, 2]
                terms = _stage_values(b, i, x, y, theta, mates, stage)
                for k in range(7):
                    out[b, c, i - first, k] = terms[k]


@njit(cache=True, error_model="numpy")
def _total_cost_kernel(
    poses: NDArray[np.float64],
    controls: NDArray[np.float64],
    weights: NDArray[np.float64],
    previous_command: NDArray[np.float64],
    first: int,
    out: NDArray[np.float64],
    *fields: Any,
) -> None:  # pragma: no cover - compiled
    stage = StageInputs(*fields)
    information = np.empty((poses.shape[2], 3))
    for b in range(poses.shape[0]):
        _mates_information(b, stage, information)
        for c in range(poses.shape[1]):
            total = 0.0
            for i in range(first, poses.shape[2]):
                mates = (information[i, 0], information[i, 1], information[i, 2])
                x, y, theta = poses[b, c, i, 0], poses[b, c, i, 1], poses[b, c, i, 2]
                terms = _stage_values(b, i, x, y, theta, mates, stage)
                for k in range(6):
                    total += weights[b, k] * terms[k]
                total += weights[b, 0] * stage.information_balance * terms[6]
            out[b, c] = total + weights[b, 6] * effort_value(controls[b, c], previous_command[b])
