"""The NMPFC objective, eq. (1) of the paper, over the prediction and control horizons.

``J = sum_{i=N1..Np} sum_term w_term * term(k + i) + w_CE * CE(U(k) .. U(k + Nc - 1))``

with every term computed by :mod:`envs.cost_terms` (the same code as the environment's reward)
and the weights ``w`` switched by the protection zones from the clearances *now*
(:func:`envs.cost_terms.protection_weights`). Evaluation is batched over ``B`` robots and ``C``
candidate control sequences per robot, with no Python loop over steps or candidates.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from controllers.nmpfc.model import Scene
from envs.cost_terms import (
    TERM_KEYS,
    CostParams,
    covariance_term,
    distance_term,
    effort_term,
    mate_clearance,
    mate_term,
    obstacle_term,
    orientation_term,
    position_term,
    protection_weights,
)
from envs.sensing import NoiseModel

STATE_KEYS: tuple[str, ...] = TERM_KEYS[:6]
"""The terms summed over the prediction horizon; the last key, CE, is summed over Nc."""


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

    def stage_terms(
        self, scene: Scene, poses: NDArray[np.float64]
    ) -> dict[str, NDArray[np.float64]]:
        """Unweighted state terms ``(B, C, n)`` at the summed steps ``N1..Np``.

        Args:
            scene: the decoded observations.
            poses: ``(B, C, Np, 3)`` predicted robot poses from the predictor.
        """
        first = self.prediction_start - 1
        robot_xy = poses[:, :, first:, 0:2]
        target_xy = scene.target_xy[:, None, first:]
        mates_xy = scene.mates_xy[:, None, first:]
        mate_mask = scene.mate_mask[:, None, None, :]
        capsules = scene.capsules[:, None, None]
        capsule_mask = scene.capsule_mask[:, None, None, :]
        params, radius = self.params, self.robot_radius_m
        return {
            "C": covariance_term(robot_xy, mates_xy, mate_mask, target_xy, self.noise, params),
            "D": distance_term(robot_xy, self.attraction_target(scene, robot_xy, first), params),
            "Or": orientation_term(robot_xy, poses[:, :, first:, 2], target_xy),
            "P": position_term(robot_xy, target_xy, scene.target_velocity[:, None, None], params),
            "M": mate_term(robot_xy, mates_xy, mate_mask, radius, params),
            "Ob": obstacle_term(robot_xy, capsules, capsule_mask, radius, params),
        }

    def attraction_target(
        self, scene: Scene, robot_xy: NDArray[np.float64], first: int
    ) -> NDArray[np.float64]:
        """Point ``(B, C, n, 2)`` whose straight distance from the robot is its path length.

        Where the way is blocked (see :mod:`controllers.nmpfc.model`) the path runs through the
        detour point ``g``: the point on the ray from the robot through ``g`` at distance
        ``|g - x| + |target - g|`` stands for the target, so :func:`distance_term` measures
        ``abs(D_val - path length)``. Elsewhere it is the target itself.
        """
        anchor = scene.attraction_anchor[:, None, first:]
        if not scene.blocked.any():
            return anchor
        away = anchor - robot_xy
        # Unblocked rows have nothing remaining, so their point is the target itself.
        scale = scene.detour_remaining_m[:, None, first:] / np.maximum(
            np.hypot(away[..., 0], away[..., 1]), 1e-9
        )
        return anchor + away * scale[..., None]

    def effort(self, scene: Scene, controls: NDArray[np.float64]) -> NDArray[np.float64]:
        """Unweighted CE ``(B, C)`` of controls ``(B, C, Nc, 3)``."""
        # effort_term concatenates the previous command with the plan, which needs full shapes.
        previous = np.broadcast_to(scene.previous_command[:, None, :], (*controls.shape[:2], 3))
        return effort_term(controls, previous)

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
        terms = self.stage_terms(scene, poses)
        stacked = np.stack([terms[key] for key in STATE_KEYS], axis=-1)
        state_cost = np.einsum("bcnk,bk->bc", stacked, weights[:, :6])
        return state_cost + weights[:, 6:7] * self.effort(scene, controls)
