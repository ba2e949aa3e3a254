"""The NMPFC objective, eq. (1) of the paper, over the prediction and control horizons.

``J = sum_{i=N1..Np} sum_term w_term * term(k + i) + w_CE * CE(U(k) .. U(k + Nc - 1))``

with every stage evaluated by :func:`envs.cost.stage_values`, the kernel of the environment's
reward, and the weights ``w`` switched by the protection zones: from the clearances *now*, once
per solve (:func:`envs.cost.switched_weights`; ``NMPFCConfig.zone_switch`` "now"), or at every
predicted state from that state's clearances (:func:`envs.cost.stage.predicted_zone_factors`;
"predicted"), as the reward switches them at every state it scores. Evaluation is batched
over ``B`` robots and ``C`` candidate control sequences per robot in one compiled kernel that
calls the stage kernel state by state, so no temporaries are built per term. What does not
depend on the candidate, the mates' share of the merged information, is summed once per robot
and step.

The distance term is the expert's own reading: the geodesic distance of the robot's field
(:mod:`controllers.planning`) where it has one, else the path through the detour point where
the way is blocked (:mod:`controllers.nmpfc.model`), else the straight line as in the reward.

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

from controllers.nmpfc.gradient import chain_stage_gradient, stage_terms_and_gradient
from controllers.nmpfc.model import Scene
from controllers.nmpfc.solver import (
    RpropBox,
    RpropSettings,
    best_start,
    clip_into,
    fill_neighbours,
    rprop_move,
    rprop_update,
    shear_gradient,
    sheared_bound,
    to_sheared,
    unshear_into,
)
from controllers.planning import STATUS_OK as PLAN_OK
from controllers.planning import field_value
from envs.cost import TERM_KEYS, CostParams, compile_cost, stage_values, switched_weights
from envs.cost.gradients import effort_gradient
from envs.cost.stage import predicted_zone_factors
from envs.cost.terms import distance_value, effort_value, information_sum, merged_entries
from envs.kinematics import RolloutConstants, integrate, integrate_tangents
from envs.sensing import NoiseModel

STATE_KEYS: tuple[str, ...] = TERM_KEYS[:6]
"""The terms summed over the prediction horizon; the last key, CE, is summed over Nc."""
INFORMATION_KEY = "I"
""":meth:`Objective.stage_terms` key of the information balance, weighted as part of C."""


class SceneArrays(NamedTuple):
    """What the compiled objective reads of a :class:`Scene`, for robot ``b`` at step ``i``; the
    parameters come from the cost record (:func:`envs.cost.compile_cost`)."""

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

    @classmethod
    def of(cls, scene: Scene) -> SceneArrays:
        return cls(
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
        )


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
    zones_predicted: bool = False
    """The protection zones switch at every predicted state, from that state's clearances, as
    the reward switches them at every state it scores; False: once per solve, from the
    clearances now (see the module)."""

    @cached_property
    def cost_record(self) -> NDArray[np.void]:
        """The parameters as the compiled kernels read them (:func:`envs.cost.compile_cost`)."""
        return compile_cost(self.params, self.noise, self.information_balance, self.zones_predicted)

    def weights(
        self, scene: Scene, obstacle_clearance_now: NDArray[np.float64]
    ) -> NDArray[np.float64]:
        """``(B, 7)`` weights in :data:`TERM_KEYS` order after the protection-zone switch from
        the clearances now; with :attr:`zones_predicted` the nominal weights, which the kernels
        switch at every predicted state."""
        out = np.empty((scene.size, len(TERM_KEYS)))
        if self.zones_predicted:
            out[:] = self.params.weights
            return out
        switched_weights(
            self.cost_record,
            scene.mates_now,
            scene.mate_mask,
            obstacle_clearance_now,
            scene.capsule_mask,
            self.robot_radius_m,
            out,
        )
        return out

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
        no_controls = np.zeros((b, c, 1, 3))
        no_weights = np.zeros((b, len(TERM_KEYS)))
        _horizon_kernel(
            poses,
            no_controls,
            no_weights,
            scene.previous_command,
            first,
            self.cost_record,
            self.robot_radius_m,
            self.field_resolution_m,
            terms,
            np.empty((b, c)),
            *SceneArrays.of(scene),
        )
        return {key: terms[..., k] for k, key in enumerate(keys)}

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
        _horizon_kernel(
            poses,
            controls,
            weights,
            scene.previous_command,
            self.prediction_start - 1,
            self.cost_record,
            self.robot_radius_m,
            self.field_resolution_m,
            _NO_TERMS,
            out,
            *SceneArrays.of(scene),
        )
        return out

    def gradient(
        self,
        scene: Scene,
        weights: NDArray[np.float64],
        rollout: RolloutConstants,
        controls: NDArray[np.float64],
    ) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
        """The cost ``(B, C)`` of candidate controls ``(B, C, Nc, 3)`` through the rollout, as
        :meth:`minimise` sees it, and its analytic gradient ``(B, C, Nc * 3)`` with respect to
        the flat controls (:mod:`controllers.nmpfc.gradient`).

        Args:
            scene: the decoded observations.
            weights: ``(B, 7)`` from :meth:`weights`.
            rollout: the predictor's rollout (:attr:`Predictor.rollout`).
            controls: ``(B, C, Nc, 3)`` candidate controls (physical units).
        """
        controls = np.ascontiguousarray(controls, dtype=np.float64)
        b, c, nc = controls.shape[:3]
        values = np.empty((b, c))
        gradients = np.empty((b, c, nc * 3))
        _gradient_kernel(
            controls,
            *self._solve_arguments(scene, weights, rollout),
            values,
            gradients,
            *SceneArrays.of(scene),
        )
        return values, gradients

    def minimise(
        self,
        scene: Scene,
        weights: NDArray[np.float64],
        rollout: RolloutConstants,
        starts: NDArray[np.float64],
        moves: NDArray[np.float64],
        lower: NDArray[np.float64],
        upper: NDArray[np.float64],
        settings: RpropSettings,
        *,
        analytic: bool = False,
        shear: NDArray[np.float64] | None = None,
    ) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
        """iRprop- on :meth:`evaluate` of the rollout's poses, in one compiled call.

        The same points and values, bit for bit, as
        :func:`~controllers.nmpfc.solver.irprop_minus` from ``starts`` plus the best of the
        direction starts ``moves`` by their cost (the first in a tie or at a NaN, as argmin),
        over the objective ``evaluate(scene, weights, rollout poses, controls)``.

        Args:
            scene: the decoded observations, ``B`` robots.
            weights: ``(B, 7)`` from :meth:`weights`.
            rollout: the predictor's rollout (:attr:`Predictor.rollout`).
            starts: ``(B, S, n)`` start points, ``n = Nc * 3`` flat controls.
            moves: ``(D, n)`` direction starts (``D = 0``: none).
            lower: ``(n,)`` lower bounds.
            upper: ``(n,)`` upper bounds.
            settings: iteration budget and step adaptation.
            analytic: take the analytic gradient (:meth:`gradient`) at each point instead of
                central differences; then the points are no longer ``irprop_minus``'s.
            shear: ``(n,)`` search the controls in these sheared coordinates
                (:func:`~controllers.nmpfc.solver.to_sheared`, the box sheared alike); None:
                the plain controls. The starts, the moves and the result are plain controls.

        Returns:
            The best point ``(B, n)`` and its cost ``(B,)``.
        """
        box = settings.box(lower, upper, shear)
        all_starts = settings.all_starts_iterations
        n_problems, n = starts.shape[0], starts.shape[2]
        best_x = np.empty((n_problems, n))
        best_value = np.empty(n_problems)
        _solve_kernel(
            np.ascontiguousarray(clip_into(to_sheared(starts, box.shear), box), dtype=np.float64),
            np.ascontiguousarray(moves, dtype=np.float64).reshape(-1, n),
            box,
            int(settings.iterations),
            0 if all_starts is None else int(all_starts),
            bool(analytic),
            *self._solve_arguments(scene, weights, rollout),
            best_x,
            best_value,
            *SceneArrays.of(scene),
        )
        return best_x, best_value

    def _solve_arguments(
        self, scene: Scene, weights: NDArray[np.float64], rollout: RolloutConstants
    ) -> tuple[Any, ...]:
        """The arguments :func:`_gradient_kernel` and :func:`_solve_kernel` both take, in their
        order, from ``heading`` to ``constants`` (what :func:`_solve_context` gathers)."""
        return (
            scene.heading,
            scene.body_velocity,
            scene.previous_command,
            np.ascontiguousarray(weights, dtype=np.float64),
            self.prediction_start - 1,
            self.cost_record,
            self.robot_radius_m,
            self.field_resolution_m,
            rollout,
        )


_NO_TERMS = np.empty((0, 0, 0, 0))
"""The ``terms_out`` of :func:`_horizon_kernel` that asks for the total cost."""


# Inlined by numba: a call would copy the SceneArrays tuple for every state.
@njit(cache=True, error_model="numpy", inline="always")
def _distance_at(
    cost: Any,
    field_resolution_m: float,
    b: int,
    i: int,
    x: float,
    y: float,
    scene: SceneArrays,
) -> float:  # pragma: no cover - compiled
    """The D term of robot ``b`` at ``(x, y)`` at step ``i``, as the expert reads the way."""
    target_x, target_y = scene.target_xy[b, i, 0], scene.target_xy[b, i, 1]
    if scene.field_status[b] == PLAN_OK:
        # The geodesic distance term, read from the robot's field (controllers.planning).
        return field_value(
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
    # Where the way is blocked (see controllers.nmpfc.model) the path runs through the detour
    # point g: the point on the ray from the robot through g at distance |g - x| + |target - g|
    # stands for the target, so distance_value measures abs(D_val - path length).
    point_x, point_y = scene.attraction_anchor[b, i, 0], scene.attraction_anchor[b, i, 1]
    if scene.blocked[b]:
        away_x, away_y = point_x - x, point_y - y
        scale = scene.detour_remaining_m[b, i] / max(math.hypot(away_x, away_y), 1e-9)
        point_x, point_y = point_x + away_x * scale, point_y + away_y * scale
    return distance_value(point_x - x, point_y - y, cost.desired_distance_m)


@njit(cache=True, error_model="numpy", inline="always")
def _stage_at(
    cost: Any,
    robot_radius_m: float,
    field_resolution_m: float,
    b: int,
    i: int,
    x: float,
    y: float,
    theta: float,
    mates_information: tuple[float, float, float],
    scene: SceneArrays,
    capsule_clearance: NDArray[np.float64],
) -> tuple[
    float, float, float, float, float, float, float, float, float
]:  # pragma: no cover - compiled
    """C, D, Or, P, M, Ob and I of robot ``b`` at pose ``(x, y, theta)`` at step ``i``, given
    the mates' information then (:func:`_mates_information`), and the depths inside the mate
    and the obstacle protection zones there (:func:`envs.cost.stage_values`)."""
    target_x, target_y = scene.target_xy[b, i, 0], scene.target_xy[b, i, 1]
    distance = _distance_at(cost, field_resolution_m, b, i, x, y, scene)
    return stage_values(
        cost,
        x,
        y,
        theta,
        target_x,
        target_y,
        scene.target_velocity[b, 0],
        scene.target_velocity[b, 1],
        merged_entries(target_x - x, target_y - y, mates_information, cost.noise_coefficients),
        distance,
        scene.mates_xy[b, i],
        scene.mate_mask[b],
        scene.capsules[b],
        scene.capsule_mask[b],
        robot_radius_m,
        capsule_clearance,
    )


@njit(cache=True, error_model="numpy", inline="always")
def _mates_information(
    cost: Any, b: int, scene: SceneArrays, out: NDArray[np.float64]
) -> None:  # pragma: no cover - compiled
    """The mates' summed information ``(xx, xy, yy)`` at each step into ``out`` ``(Np, 3)``."""
    for i in range(out.shape[0]):
        out[i, 0], out[i, 1], out[i, 2] = information_sum(
            scene.mates_xy[b, i],
            scene.mate_mask[b],
            scene.target_xy[b, i, 0],
            scene.target_xy[b, i, 1],
            cost.noise_coefficients,
        )


@njit(cache=True, error_model="numpy", inline="always")
def _add_stage(
    total: float,
    weights: NDArray[np.float64],
    information_balance: float,
    terms: tuple[float, float, float, float, float, float, float],
    factors: tuple[float, float, float],
) -> float:  # pragma: no cover - compiled
    """``total`` plus one stage's weighted terms (:func:`_stage_at`), in eq. (1)'s order, the
    weights times the stage's zone ``factors`` on (C, D, Or, P), M and Ob
    (:func:`envs.cost.stage.predicted_zone_factors`; a factor of 1.0 leaves a weight as it is,
    bit for bit)."""
    attraction, repulsion_mates, repulsion_obstacles = factors
    for k in range(4):
        total += weights[k] * attraction * terms[k]
    total += weights[4] * repulsion_mates * terms[4]
    total += weights[5] * repulsion_obstacles * terms[5]
    return total + weights[0] * attraction * information_balance * terms[6]


@njit(cache=True, error_model="numpy", inline="always")
def _candidate_cost(
    cost: Any,
    robot_radius_m: float,
    field_resolution_m: float,
    b: int,
    first: int,
    poses: NDArray[np.float64],
    controls: NDArray[np.float64],
    weights: NDArray[np.float64],
    previous_command: NDArray[np.float64],
    information: NDArray[np.float64],
    scene: SceneArrays,
    clearance: NDArray[np.float64],
) -> float:  # pragma: no cover - compiled
    """Total cost of robot ``b``'s candidate ``controls`` ``(Nc, 3)`` with its ``poses``
    ``(Np, 3)``, given its weights ``(7,)`` and the mates' information
    (:func:`_mates_information`)."""
    total = 0.0
    for i in range(first, poses.shape[0]):
        mates = (information[i, 0], information[i, 1], information[i, 2])
        c, d, orientation, position, m, ob, imbalance, mate_in, obstacle_in = _stage_at(
            cost,
            robot_radius_m,
            field_resolution_m,
            b,
            i,
            poses[i, 0],
            poses[i, 1],
            poses[i, 2],
            mates,
            scene,
            clearance,
        )
        total = _add_stage(
            total,
            weights,
            cost.information_balance,
            (c, d, orientation, position, m, ob, imbalance),
            predicted_zone_factors(cost, mate_in, obstacle_in),
        )
    return total + weights[6] * effort_value(controls, previous_command)


@njit(cache=True, error_model="numpy", inline="always")
def _value_and_gradient(
    solve: tuple[Any, ...],
    b: int,
    pose: NDArray[np.float64],
    controls: NDArray[np.float64],
    gradient: NDArray[np.float64],
) -> float:  # pragma: no cover - compiled
    """Total cost of robot ``b``'s candidate ``controls`` ``(Nc, 3)`` from ``pose`` through the
    rollout, and its analytic gradient into ``gradient`` ``(Nc * 3,)``, in one pass over the
    stages; the cost is :func:`_candidate_cost`'s bit for bit.

    ``solve`` is :func:`_solve_context`: what every candidate of a solve shares.
    """
    cost, radius, resolution, first, constants, velocity, weights, previous, information = solve[:9]
    scene, poses, tangents, work = solve[9:13]
    integrate_tangents(pose, velocity[b], controls, constants, poses, tangents, work)
    own_weights = weights[b]
    for j in range(gradient.shape[0]):
        gradient[j] = 0.0
    total = 0.0
    for i in range(first, poses.shape[0]):
        x, y, theta = poses[i, 0], poses[i, 1], poses[i, 2]
        terms, pose_gradient, factors = stage_terms_and_gradient(
            cost,
            radius,
            resolution,
            b,
            i,
            x,
            y,
            theta,
            (information[i, 0], information[i, 1], information[i, 2]),
            _distance_at(cost, resolution, b, i, x, y, scene),
            own_weights,
            scene,
        )
        total = _add_stage(total, own_weights, cost.information_balance, terms, factors)
        chain_stage_gradient(pose_gradient, tangents[i], gradient)
    effort_gradient(controls, previous[b], own_weights[6], gradient)
    return total + own_weights[6] * effort_value(controls, previous[b])


@njit(cache=True, error_model="numpy", inline="always")
def _rollout_cost(
    solve: tuple[Any, ...], b: int, pose: NDArray[np.float64], controls: NDArray[np.float64]
) -> float:  # pragma: no cover - compiled
    """Total cost of robot ``b``'s candidate ``controls`` ``(Nc, 3)`` from ``pose`` through the
    rollout (:func:`_candidate_cost`), without the gradient; ``solve`` is
    :func:`_solve_context`."""
    cost, radius, resolution, first, constants, velocity, weights, previous, information = solve[:9]
    scene, poses, clearance, velocities = solve[9], solve[10], solve[13], solve[14]
    integrate(pose, velocity[b], controls, constants, poses, velocities)
    return _candidate_cost(
        cost,
        radius,
        resolution,
        b,
        first,
        poses,
        controls,
        weights[b],
        previous[b],
        information,
        scene,
        clearance,
    )


@njit(cache=True, error_model="numpy", inline="always")
def _solve_context(
    cost: Any,
    robot_radius_m: float,
    field_resolution_m: float,
    first: int,
    constants: RolloutConstants,
    body_velocity: NDArray[np.float64],
    weights: NDArray[np.float64],
    previous_command: NDArray[np.float64],
    scene: SceneArrays,
    n: int,
) -> tuple[Any, ...]:  # pragma: no cover - compiled
    """What every candidate of a solve of ``n`` flat controls shares, as
    :func:`_value_and_gradient` reads it: the cost record, the robot radius, the field
    resolution, the first summed step, the rollout constants, the body velocities ``(B, 3)``,
    the weights ``(B, 7)``, the previous commands ``(B, 3)``, the mates' information
    ``(Np, 3)`` (:func:`_mates_information`, of the robot being solved), the scene, and the
    buffers: poses ``(Np, 3)``, their tangents ``(Np, 3, n)``, the rollout's scratch, the
    obstacle clearances ``(K,)`` and the rollout's velocities ``(Np, 3)``."""
    n_steps = constants.step_control.shape[0]
    return (
        cost,
        robot_radius_m,
        field_resolution_m,
        first,
        constants,
        body_velocity,
        weights,
        previous_command,
        np.empty((n_steps, 3)),
        scene,
        np.empty((n_steps, 3)),
        np.empty((n_steps, 3, n)),
        np.empty((10, max(n, 3))),
        np.empty(scene.capsule_mask.shape[1]),
        np.empty((n_steps, 3)),
    )


# The kernels take the SceneArrays fields as separate arguments and rebuild the tuple inside:
# numba types a NamedTuple argument field by field in Python on every call, arrays in C.


@njit(cache=True, error_model="numpy")
def _horizon_kernel(
    poses: NDArray[np.float64],
    controls: NDArray[np.float64],
    weights: NDArray[np.float64],
    previous_command: NDArray[np.float64],
    first: int,
    cost_record: NDArray[Any],
    robot_radius_m: float,
    field_resolution_m: float,
    terms_out: NDArray[np.float64],
    total_out: NDArray[np.float64],
    *fields: Any,
) -> None:  # pragma: no cover - compiled
    """The stage terms ``(B, C, n, 7)`` into ``terms_out`` where it is not empty, else the total
    cost ``(B, C)`` of the candidates into ``total_out``."""
    cost = cost_record[0]
    scene = SceneArrays(*fields)
    information = np.empty((poses.shape[2], 3))
    clearance = np.empty(scene.capsule_mask.shape[1])
    for b in range(poses.shape[0]):
        _mates_information(cost, b, scene, information)
        for c in range(poses.shape[1]):
            if terms_out.size == 0:
                total_out[b, c] = _candidate_cost(
                    cost,
                    robot_radius_m,
                    field_resolution_m,
                    b,
                    first,
                    poses[b, c],
                    controls[b, c],
                    weights[b],
                    previous_command[b],
                    information,
                    scene,
                    clearance,
                )
                continue
            for i in range(first, poses.shape[2]):
                mates = (information[i, 0], information[i, 1], information[i, 2])
                terms = _stage_at(
                    cost,
                    robot_radius_m,
                    field_resolution_m,
                    b,
                    i,
                    poses[b, c, i, 0],
                    poses[b, c, i, 1],
                    poses[b, c, i, 2],
                    mates,
                    scene,
                    clearance,
                )
                for k in range(7):
                    terms_out[b, c, i - first, k] = terms[k]


@njit(cache=True, error_model="numpy")
def _gradient_kernel(
    controls: NDArray[np.float64],
    heading: NDArray[np.float64],
    body_velocity: NDArray[np.float64],
    previous_command: NDArray[np.float64],
    weights: NDArray[np.float64],
    first: int,
    cost_record: NDArray[Any],
    robot_radius_m: float,
    field_resolution_m: float,
    constants: RolloutConstants,
    values_out: NDArray[np.float64],
    gradients_out: NDArray[np.float64],
    *fields: Any,
) -> None:  # pragma: no cover - compiled
    """:meth:`Objective.gradient`: the value and the analytic gradient of every candidate."""
    cost = cost_record[0]
    scene = SceneArrays(*fields)
    solve = _solve_context(
        cost,
        robot_radius_m,
        field_resolution_m,
        first,
        constants,
        body_velocity,
        weights,
        previous_command,
        scene,
        gradients_out.shape[2],
    )
    information = solve[8]
    pose = np.zeros(3)
    for b in range(controls.shape[0]):
        _mates_information(cost, b, scene, information)
        pose[2] = heading[b]
        for c in range(controls.shape[1]):
            values_out[b, c] = _value_and_gradient(
                solve, b, pose, controls[b, c], gradients_out[b, c]
            )


@njit(cache=True, error_model="numpy")
def _solve_kernel(
    starts: NDArray[np.float64],
    moves: NDArray[np.float64],
    box: RpropBox,
    iterations: int,
    all_starts_iterations: int,
    analytic: bool,
    heading: NDArray[np.float64],
    body_velocity: NDArray[np.float64],
    previous_command: NDArray[np.float64],
    weights: NDArray[np.float64],
    first: int,
    cost_record: NDArray[Any],
    robot_radius_m: float,
    field_resolution_m: float,
    constants: RolloutConstants,
    best_x: NDArray[np.float64],
    best_value: NDArray[np.float64],
    *fields: Any,
) -> None:  # pragma: no cover - compiled
    """The whole iRprop- solve of every robot, as :func:`~controllers.nmpfc.solver.irprop_minus`
    over :meth:`Objective.evaluate` of the predictor's rollout would run it, into ``best_x``
    ``(B, n)`` and ``best_value`` ``(B,)``.

    ``starts`` ``(B, S, n)``, in the box's sheared coordinates, lie in the box; the direction
    starts ``moves`` ``(D, n)`` (``D`` may be 0, plain controls) are screened by their cost and
    the best one joins them as the last start. Step sizes are absolute; ``all_starts_iterations``
    0 runs every start to the end. ``best_x`` is in plain controls.
    """
    cost = cost_record[0]
    scene = SceneArrays(*fields)
    n = starts.shape[2]
    nc = n // 3
    n_starts = starts.shape[1] + (1 if moves.shape[0] > 0 else 0)
    solve = _solve_context(
        cost,
        robot_radius_m,
        field_resolution_m,
        first,
        constants,
        body_velocity,
        weights,
        previous_command,
        scene,
        n,
    )
    information = solve[8]
    pose = np.zeros(3)
    x = np.empty((n_starts, n))
    step = np.empty((n_starts, n))
    previous_gradient = np.empty((n_starts, n))
    points = np.empty((n_starts, 2 * n + 1, n))
    values = np.empty((n_starts, 2 * n + 1))
    screened = np.empty((moves.shape[0], 1))
    gradient = np.zeros((n_starts, n))
    plain = np.empty(n)
    best_z = np.empty(n)
    shear = box.shear
    for b in range(starts.shape[0]):
        _mates_information(cost, b, scene, information)
        pose[2] = heading[b]
        for d in range(moves.shape[0]):
            screened[d, 0] = _rollout_cost(solve, b, pose, moves[d].reshape((nc, 3)))
        for s in range(starts.shape[1]):
            x[s] = starts[b, s]
        if moves.shape[0] > 0:
            chosen = best_start(screened, moves.shape[0])
            move = moves[chosen]
            for i in range(n):
                value = move[i] + shear[i] * move[i - 1] if shear[i] != 0.0 else move[i]
                x[n_starts - 1, i] = sheared_bound(value, i, x[n_starts - 1], box)
        for s in range(n_starts):
            step[s] = box.warm_initial_step if s == 0 else box.initial_step
            previous_gradient[s] = 0.0
        best_z[:] = x[0]
        best_value[b] = np.inf
        count = n_starts
        for iteration in range(iterations):
            for s in range(count):
                if analytic:
                    unshear_into(x[s], shear, plain)
                    values[s, 0] = _value_and_gradient(
                        solve, b, pose, plain.reshape((nc, 3)), gradient[s]
                    )
                    shear_gradient(gradient[s], shear)
                    continue
                fill_neighbours(x[s], box, points[s])
                for p in range(2 * n + 1):
                    unshear_into(points[s, p], shear, plain)
                    values[s, p] = _rollout_cost(solve, b, pose, plain.reshape((nc, 3)))
            start = best_start(values, count)
            if values[start, 0] < best_value[b]:
                best_value[b] = values[start, 0]
                best_z[:] = x[start]
            if iteration == iterations - 1:
                break
            if iteration + 1 == all_starts_iterations and count > 1:
                # Only the best start continues, from where it stands.
                if start != 0:
                    x[0] = x[start]
                    step[0] = step[start]
                    previous_gradient[0] = previous_gradient[start]
                    values[0] = values[start]
                    points[0] = points[start]
                    gradient[0] = gradient[start]
                count = 1
            for s in range(count):
                if analytic:
                    for i in range(n):
                        rprop_move(i, gradient[s, i], x[s], step[s], previous_gradient[s], box)
                else:
                    rprop_update(values[s], points[s], x[s], step[s], previous_gradient[s], box)
        unshear_into(best_z, shear, best_x[b])
