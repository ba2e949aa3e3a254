"""The omnidirectional camera: range, line of sight, and line-of-sight-aligned noise.

Noise (DESIGN.md section 3): a target seen at distance ``d`` along bearing ``beta`` is observed
with Gaussian noise of covariance ``Rot(beta) diag(sr^2, st^2) Rot(beta)^T`` where the radial and
tangential standard deviations grow linearly with distance. The same model gives the *predicted*
observation covariance that the covariance cost term minimises, so it lives here once.
Line-of-sight queries themselves go through the physics world (:mod:`envs.physics`).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numba import njit
from numpy.typing import NDArray

from envs.validation import is_real_number


@dataclass(frozen=True, kw_only=True)
class NoiseModel:
    """Standard deviations of a target observation, linear in distance ``d`` (m)."""

    radial_std_m: float = 0.02
    """Radial standard deviation at zero distance (m)."""
    radial_std_per_m: float = 0.04
    """Growth of the radial standard deviation per metre of distance (m/m)."""
    tangential_std_m: float = 0.01
    """Tangential standard deviation at zero distance (m)."""
    tangential_std_per_m: float = 0.02
    """Growth of the tangential standard deviation per metre of distance (m/m)."""

    def __post_init__(self) -> None:
        for name in ("radial_std_m", "tangential_std_m"):
            if not is_real_number(getattr(self, name)) or getattr(self, name) <= 0:
                raise ValueError(f"NoiseModel.{name} must be positive, got {getattr(self, name)!r}")
        for name in ("radial_std_per_m", "tangential_std_per_m"):
            if not is_real_number(getattr(self, name)) or getattr(self, name) < 0:
                raise ValueError(
                    f"NoiseModel.{name} must be non-negative, got {getattr(self, name)!r}"
                )

    def std(
        self, distance_m: NDArray[np.float64]
    ) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
        """Radial and tangential standard deviations at the given distances."""
        d = np.asarray(distance_m, dtype=np.float64)
        return (
            self.radial_std_m + self.radial_std_per_m * d,
            self.tangential_std_m + self.tangential_std_per_m * d,
        )

    @property
    def coefficients(self) -> NDArray[np.float64]:
        """``[radial_std_m, radial_std_per_m, tangential_std_m, tangential_std_per_m]``."""
        return np.array(
            [
                self.radial_std_m,
                self.radial_std_per_m,
                self.tangential_std_m,
                self.tangential_std_per_m,
            ]
        )

    def single_robot_determinant(self, distance_m: float) -> float:
        """Determinant of one robot's observation covariance at ``distance_m`` (m^4)."""
        radial, tangential = self.std(np.asarray(distance_m))
        return float((radial * tangential) ** 2)


# error_model="numpy", as in envs.cost.terms: inf or NaN instead of raising, so callers'
# compiled code can inline this function.
@njit(cache=True, error_model="numpy")
def aligned_entries(
    dx: float, dy: float, coefficients: NDArray[np.float64], inverse: bool
) -> tuple[float, float, float]:  # pragma: no cover - compiled
    """``(xx, xy, yy)`` of ``Rot(beta) diag(sr^2, st^2) Rot(beta)^T`` (or of its inverse) for a
    target at ``(dx, dy)`` from the observer. A target at the observer's own position has no
    bearing and gets the radial variance along x."""
    distance_sq = dx * dx + dy * dy
    distance = math.sqrt(distance_sq)
    along = coefficients[0] + coefficients[1] * distance
    across = coefficients[2] + coefficients[3] * distance
    along *= along
    across *= across
    if inverse:
        along, across = 1.0 / along, 1.0 / across
    # A floored denominator, not a branch around the division: the compiler may evaluate both
    # sides of a branch, and 0 / 0 would raise numpy's "invalid value" flag.
    inverse_distance_sq = 1.0 / max(distance_sq, 1e-18)
    cc = dx * dx * inverse_distance_sq if distance_sq > 1e-18 else 1.0
    cs = dx * dy * inverse_distance_sq
    spread = along - across
    return across + cc * spread, cs * spread, along - cc * spread


@njit(cache=True, error_model="numpy")
def camera_readings(
    robot_pose: NDArray[np.float64],
    target_xy: NDArray[np.float64],
    draws: NDArray[np.float64],
    coefficients: NDArray[np.float64],
    noise_enabled: bool,
    distance: NDArray[np.float64],
    observation: NDArray[np.float64],
    covariance: NDArray[np.float64],
) -> None:  # pragma: no cover - compiled
    """Every robot's distance to the target, noisy observation and its covariance, in one call.

    Args:
        robot_pose: ``(N, 3)`` x, y, theta of the observers.
        target_xy: ``(2,)`` the true target position.
        draws: ``(N, 2)`` standard normal draws, along and across the line of sight.
        coefficients: :attr:`NoiseModel.coefficients`.
        noise_enabled: add the noise (else the observation is exact).
        distance: ``(N,)`` output, distance to the target (m).
        observation: ``(N, 2)`` output, observed target position (m).
        covariance: ``(N, 2, 2)`` output, covariance of the observation (m^2).
    """
    tx, ty = target_xy[0], target_xy[1]
    for i in range(robot_pose.shape[0]):
        dx, dy = tx - robot_pose[i, 0], ty - robot_pose[i, 1]
        d = math.sqrt(dx * dx + dy * dy)
        distance[i] = d
        xx, xy, yy = aligned_entries(dx, dy, coefficients, False)
        covariance[i, 0, 0] = xx
        covariance[i, 0, 1] = xy
        covariance[i, 1, 0] = xy
        covariance[i, 1, 1] = yy
        observation[i, 0] = tx
        observation[i, 1] = ty
        if noise_enabled:
            floored = d if d >= 1e-9 else 1e-9
            along_x, along_y = dx / floored, dy / floored
            radial_draw = (coefficients[0] + coefficients[1] * d) * draws[i, 0]
            tangential_draw = (coefficients[2] + coefficients[3] * d) * draws[i, 1]
            observation[i, 0] += radial_draw * along_x - tangential_draw * along_y
            observation[i, 1] += radial_draw * along_y + tangential_draw * along_x
