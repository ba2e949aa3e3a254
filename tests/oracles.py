"""Plain numpy references for the compiled fast paths, used only by tests.

Each function here is written from the design (DESIGN.md sections 2 to 4), the direct way: matrix
inverses with ``np.linalg``, rotations as matrices, loops where the maths loops. They are slow and
independent of the kernels they check, which are compared to them at ``rtol`` 1e-12, not bit for
bit: the kernels may order their floating-point operations as speed asks.
"""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import NDArray

from envs import CostParams, CTEConfig, NoiseModel, OmniModel
from envs.cte import CooperativeTargetEstimator
from envs.kinematics import RolloutPlan

RTOL = 1e-12
"""The tolerance the fast paths are held to against these references."""


# -- Perception and the cost ------------------------------------------------------------------


def observation_covariance(
    observer_xy: NDArray[np.float64], target_xy: NDArray[np.float64], noise: NoiseModel
) -> NDArray[np.float64]:
    """``Rot(beta) diag(sr^2, st^2) Rot(beta)^T`` ``(..., 2, 2)`` of a camera at ``observer_xy``."""
    delta = np.asarray(target_xy, dtype=np.float64) - np.asarray(observer_xy, dtype=np.float64)
    radial, tangential = noise.std(np.hypot(delta[..., 0], delta[..., 1]))
    bearing = np.arctan2(delta[..., 1], delta[..., 0])
    c, s = np.cos(bearing), np.sin(bearing)
    rotation = np.stack([np.stack([c, -s], -1), np.stack([s, c], -1)], -2)
    variances = np.zeros((*bearing.shape, 2, 2))
    variances[..., 0, 0] = radial**2
    variances[..., 1, 1] = tangential**2
    return rotation @ variances @ np.swapaxes(rotation, -1, -2)


def merged_covariance(
    observers_xy: NDArray[np.float64], target_xy: NDArray[np.float64], noise: NoiseModel
) -> NDArray[np.float64]:
    """``(sum_i Sigma_i^-1)^-1`` of the observers ``(N, 2)`` (DESIGN.md section 3)."""
    information = np.linalg.inv(observation_covariance(observers_xy, target_xy, noise))
    return np.asarray(np.linalg.inv(information.sum(axis=0)))


def capsule_clearance(
    point: NDArray[np.float64], capsules: NDArray[np.float64], point_radius: float
) -> NDArray[np.float64]:
    """Clearance ``(K,)`` from a disc at ``point`` to each capsule ``(K, 5)`` (m)."""
    a, b, radius = capsules[:, 0:2], capsules[:, 2:4], capsules[:, 4]
    along = b - a
    length_sq = np.einsum("ki,ki->k", along, along)
    with np.errstate(invalid="ignore", divide="ignore"):
        t = np.where(length_sq > 0, np.einsum("ki,ki->k", point - a, along) / length_sq, 0.0)
    nearest = a + np.clip(t, 0.0, 1.0)[:, None] * along
    return np.asarray(np.linalg.norm(point - nearest, axis=1) - radius - point_radius)


def avoidance(clearance: NDArray[np.float64], influence_m: float, params: CostParams) -> float:
    """The M or Ob term of the clearances ``(K,)``, in ``params.avoidance_form``."""
    floored = np.maximum(clearance, params.min_clearance_m)
    if params.avoidance_form == "linear":
        return float(np.maximum(1.0 - clearance / influence_m, 0.0).sum())
    if params.avoidance_form == "inverse_square":
        return float((1.0 / floored**2).sum())
    inside = clearance <= influence_m
    return float((0.5 * (1.0 / floored[inside] - 1.0 / influence_m) ** 2).sum())


def obstacle_clearances(clearance: NDArray[np.float64], params: CostParams) -> NDArray[np.float64]:
    """The clearances ``(K,)`` the Ob term reads: all of them, or under
    ``obstacle_aggregate="nearest"`` the least one alone."""
    if params.obstacle_aggregate == "sum" or len(clearance) == 0:
        return clearance
    return np.sort(clearance)[:1]


def barrier(clearance: NDArray[np.float64], params: CostParams) -> float:
    """The Ob barrier over the clearances ``(K,)``: below ``obstacle_barrier_m`` the linear
    slope raised ``repulsion_boost`` times."""
    if params.obstacle_barrier_m == 0.0:
        return 0.0
    gap = np.maximum(params.obstacle_barrier_m - clearance, 0.0)
    return float(((params.repulsion_boost - 1.0) * gap / params.obstacle_distance_m).sum())


def target_share(distance: float, robot_radius_m: float, params: CostParams) -> float:
    """The target's share of Ob at ``distance`` (m) from the target's centre: linear within
    ``target_clearance_m`` of the robot's surface, none where that is 0, times
    ``target_clearance_gain``."""
    if params.target_clearance_m == 0.0:
        return 0.0
    share = max(1.0 - (distance - robot_radius_m) / params.target_clearance_m, 0.0)
    return params.target_clearance_gain * share


def team_weighted_terms(
    scene: tuple[NDArray[np.float64], ...],
    robot_radius_m: float,
    params: CostParams,
    noise: NoiseModel,
) -> tuple[NDArray[np.float64], NDArray[np.float64], float]:
    """The env's weighted stage terms ``(N, 7)``, the clearances ``(N, K)`` and C, from
    DESIGN.md section 4's table term by term.

    ``scene`` is what the env's kernel takes, in its order: poses ``(N, 3)``, the target's
    position and velocity ``(2,)``, capsules ``(K, 5)``, this step's and the previous step's
    commands ``(N, 3)``.
    """
    pose, target_xy, target_velocity, capsules, command, previous_command = scene
    n = len(pose)
    xy = pose[:, 0:2]
    c = np.linalg.det(merged_covariance(xy, target_xy, noise)) / (
        noise.single_robot_determinant(params.desired_distance_m)
    )
    terms = np.empty((n, 7))
    clearances = np.empty((n, len(capsules)))
    speed = float(np.hypot(*target_velocity))
    for i in range(n):
        to_target = target_xy - xy[i]
        distance = float(np.hypot(*to_target))
        bearing = math.atan2(to_target[1], to_target[0])
        heading_error = (pose[i, 2] - bearing + math.pi) % (2 * math.pi) - math.pi
        if speed <= params.static_target_speed_mps:
            position = 0.0
        else:
            position = abs(
                params.position_coefficient + to_target @ target_velocity / (distance * speed)
            )
        others = np.delete(xy, i, axis=0)
        mate_clearance = np.linalg.norm(others - xy[i], axis=1) - 2 * robot_radius_m
        clearances[i] = capsule_clearance(xy[i], capsules, robot_radius_m)
        terms[i] = [
            c,
            abs(params.desired_distance_m - distance),
            abs(heading_error),
            position,
            avoidance(mate_clearance, params.mate_distance_m, params),
            avoidance(
                obstacle_clearances(clearances[i], params), params.obstacle_distance_m, params
            )
            + barrier(obstacle_clearances(clearances[i], params), params)
            + target_share(distance, robot_radius_m, params),
            np.abs(command[i] - previous_command[i]).sum(),
        ]
        terms[i] *= zone_weights(
            params,
            zone_depth(mate_clearance, params.mate_protection_m, params.zone_ramp_m),
            zone_depth(clearances[i], params.obstacle_protection_m, params.zone_ramp_m),
        )
    return terms, clearances, float(c)


def zone_depth(clearances: NDArray[np.float64], protection_m: float, ramp_m: float) -> float:
    """The deepest of ``clearances`` inside a protection zone: 0 outside, 1 from ``ramp_m``
    inside (at once with no ramp), linear between."""
    inside = np.asarray(clearances) < protection_m
    if not inside.any():
        return 0.0
    if ramp_m <= 0:
        return 1.0
    return float(min(1.0, (protection_m - np.min(np.asarray(clearances)[inside])) / ramp_m))


def zone_weights(
    params: CostParams, mate_depth: float, obstacle_depth: float
) -> NDArray[np.float64]:
    """The weights ``(7,)`` after the protection-zone switch (paper sections 4.1, 4.2), its
    factors graded over ``zone_ramp_m`` by the depths inside the zones (0: outside, 1: full),
    along the smoothstep of the depth."""

    def graded(depth: float, factor: float) -> float:
        if depth >= 1:
            return factor
        return 1.0 if depth <= 0 else 1.0 + depth * depth * (3.0 - 2.0 * depth) * (factor - 1.0)

    factors = np.ones(7)
    if params.protection_zones:
        factors[0:4] = graded(max(mate_depth, obstacle_depth), params.attraction_cut)
        factors[4] = graded(mate_depth, params.repulsion_boost)
        factors[5] = graded(obstacle_depth, params.repulsion_boost)
    return factors * params.weights


# -- The robot's motion ---------------------------------------------------------------------


def saturate(model: OmniModel, command: NDArray[np.float64]) -> NDArray[np.float64]:
    """Clip ``(..., 3)`` to the command box, then scale so that no wheel exceeds its limit."""
    clipped = np.clip(command, model.lower, model.upper)
    peak = np.abs(clipped @ model.wheel_jacobian.T).max(axis=-1, keepdims=True)
    limit = model.max_wheel_speed_mps
    scale = np.where(peak > limit, limit / np.maximum(peak, limit), 1.0)
    return np.asarray(clipped * scale)


def rollout(
    plan: RolloutPlan,
    model: OmniModel,
    pose: NDArray[np.float64],
    body_velocity: NDArray[np.float64],
    controls: NDArray[np.float64],
) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """Poses and robot-frame velocities ``(..., n_steps, 3)`` at the end of each control period,
    over the steps and substeps of ``plan``.

    The world's substep (DESIGN.md section 2, ``envs.physics``): the body moves with the
    velocity the world set at the previous substep's heading, then the first-order lag moves the
    velocity towards the saturated command. The last control is held after ``Nc``.
    """
    shape = np.broadcast_shapes(pose.shape[:-1], body_velocity.shape[:-1], controls.shape[:-2])
    pose = np.broadcast_to(pose, (*shape, 3)).astype(np.float64)
    velocity = np.broadcast_to(body_velocity, (*shape, 3)).astype(np.float64)
    controls = np.broadcast_to(controls, (*shape, *controls.shape[-2:]))
    n_steps, substeps, h = plan.n_steps, plan.substeps, plan.substep_s
    alpha = 1.0 - math.exp(-h / model.lag_tau_s)
    set_at = pose[..., 2].copy()
    poses, velocities = np.empty((*shape, n_steps, 3)), np.empty((*shape, n_steps, 3))
    for k in range(n_steps):
        command = saturate(model, controls[..., min(k, controls.shape[-2] - 1), :])
        for _ in range(substeps):
            c, s = np.cos(set_at), np.sin(set_at)
            set_at = pose[..., 2].copy()
            pose[..., 0] += h * (c * velocity[..., 0] - s * velocity[..., 1])
            pose[..., 1] += h * (s * velocity[..., 0] + c * velocity[..., 1])
            pose[..., 2] += h * velocity[..., 2]
            velocity += alpha * (command - velocity)
        poses[..., k, :], velocities[..., k, :] = pose, velocity
    return poses, velocities


# -- The cooperative target estimator -------------------------------------------------------


def _transition_and_process(
    config: CTEConfig, period_s: float
) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """The constant-velocity model's ``F`` and ``Q`` (white acceleration noise)."""
    transition = np.eye(4)
    transition[0, 2] = transition[1, 3] = period_s
    g = np.array([[period_s**2 / 2, 0], [0, period_s**2 / 2], [period_s, 0], [0, period_s]])
    process = config.process_accel_std_mps2**2 * g @ g.T
    return transition, process


def cte_predict(cte: CooperativeTargetEstimator) -> None:
    """Propagate every track of ``cte`` one control period, in place; the position variance
    is capped by scaling the whole covariance."""
    transition, process = _transition_and_process(cte.config, cte.period_s)
    for n in range(cte.n_robots):
        cte.state[n] = transition @ cte.state[n]
        covariance = transition @ cte.covariance[n] @ transition.T + process
        largest = max(covariance[0, 0], covariance[1, 1])
        if largest > cte.config.max_position_variance_m2:
            covariance *= cte.config.max_position_variance_m2 / largest
        cte.covariance[n] = covariance
    cte.unseen_time_s += cte.period_s


def _gated_information(
    cte: CooperativeTargetEstimator,
    n: int,
    known: bool,
    slots: tuple[NDArray[np.bool_], NDArray[np.float64], NDArray[np.float64], NDArray[np.float64]],
    fused: NDArray[np.bool_],
) -> tuple[NDArray[np.float64], NDArray[np.float64], int]:
    """Robot ``n``'s information matrix and vector from the ``slots`` its gate passes (all of
    them without a track), marking ``fused``; and how many the gate rejected."""
    valid, measurement, measurement_covariance, age_s = slots
    gate_sq = cte.config.gate_sigma**2
    information, information_vector, rejected = np.zeros((2, 2)), np.zeros(2), 0
    for s in np.flatnonzero(valid[n]):
        z = measurement[n, s] + (cte.state[n, 2:4] * age_s[n, s] if known else 0.0)
        r = measurement_covariance[n, s]
        if known:
            innovation = z - cte.state[n, 0:2]
            spread = r + cte.covariance[n, 0:2, 0:2]
            if innovation @ np.linalg.solve(spread, innovation) > gate_sq:
                rejected += 1
                continue
        information += np.linalg.inv(r)
        information_vector += np.linalg.inv(r) @ z
        fused[n, s] = True
    return information, information_vector, rejected


def cte_update(
    cte: CooperativeTargetEstimator,
    valid: NDArray[np.bool_],
    measurement: NDArray[np.float64],
    measurement_covariance: NDArray[np.float64],
    age_s: NDArray[np.float64],
) -> NDArray[np.bool_]:
    """Fuse each robot's measurements ``(N, S, ...)`` of this period into ``cte``, in place.

    Measurements are moved forward by the track's velocity over their age, gated by their
    Mahalanobis distance to the track, and fused in information form; a robot without a track
    starts one at the fused position, velocity unknown. A track unfused for
    ``reacquire_after_s`` whose gate rejects every measurement starts again from them, as a new
    track. Returns the fused measurements.
    """
    slots = (valid, measurement, measurement_covariance, age_s)
    fused = np.zeros(valid.shape, dtype=bool)
    for n in range(cte.n_robots):
        known = bool(cte.known[n])
        information, information_vector, rejected = _gated_information(cte, n, known, slots, fused)
        lost = cte.unseen_time_s[n] >= cte.config.reacquire_after_s
        if not fused[n].any() and rejected > 0 and lost:
            known = False
            information, information_vector, _ = _gated_information(cte, n, known, slots, fused)
        if not fused[n].any():
            continue
        if known:
            prior = np.linalg.inv(cte.covariance[n])
            posterior_information = prior.copy()
            posterior_information[0:2, 0:2] += information
            posterior = np.linalg.inv(posterior_information)
            vector = prior @ cte.state[n]
            vector[0:2] += information_vector
            cte.state[n] = posterior @ vector
            cte.covariance[n] = 0.5 * (posterior + posterior.T)
        else:
            position_covariance = np.linalg.inv(information)
            cte.state[n] = [*(position_covariance @ information_vector), 0.0, 0.0]
            cte.covariance[n] = np.diag([0, 0, *[cte.config.initial_velocity_std_mps**2] * 2])
            cte.covariance[n, 0:2, 0:2] = position_covariance
            cte.known[n] = True
        cte.unseen_time_s[n] = 0.0
    return fused
