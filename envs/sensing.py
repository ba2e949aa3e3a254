"""The omnidirectional camera: range, line of sight, and line-of-sight-aligned noise.

Noise (DESIGN.md section 3): a target seen at distance ``d`` along bearing ``beta`` is observed
with Gaussian noise of covariance ``Rot(beta) diag(sr^2, st^2) Rot(beta)^T`` where the radial and
tangential standard deviations grow linearly with distance. The same model gives the *predicted*
observation covariance that the covariance cost term minimises, so it lives here once.
Line-of-sight queries themselves go through the physics world (:mod:`envs.physics`).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray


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
            if not np.isfinite(getattr(self, name)) or getattr(self, name) <= 0:
                raise ValueError(f"NoiseModel.{name} must be positive, got {getattr(self, name)!r}")
        for name in ("radial_std_per_m", "tangential_std_per_m"):
            if not np.isfinite(getattr(self, name)) or getattr(self, name) < 0:
                raise ValueError(
                    f"NoiseModel.{name} must be non-negative, got {getattr(self, name)!r}"
                )

    def std(self, distance_m: NDArray[np.float64]) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
        """Radial and tangential standard deviations at the given distances."""
        d = np.asarray(distance_m, dtype=np.float64)
        return (
            self.radial_std_m + self.radial_std_per_m * d,
            self.tangential_std_m + self.tangential_std_per_m * d,
        )

    def covariance(
        self, observer: NDArray[np.float64], target: NDArray[np.float64]
    ) -> NDArray[np.float64]:
        """Observation covariance ``(..., 2, 2)`` of ``target`` seen from ``observer`` (both ``(..., 2)``)."""
        delta = np.asarray(target, dtype=np.float64) - np.asarray(observer, dtype=np.float64)
        distance = np.sqrt(np.sum(delta * delta, axis=-1))
        radial, tangential = self.std(distance)
        safe = np.maximum(distance, 1e-9)
        c = np.where(distance > 1e-9, delta[..., 0] / safe, 1.0)
        s = np.where(distance > 1e-9, delta[..., 1] / safe, 0.0)
        rr, tt = radial * radial, tangential * tangential
        xx = c * c * rr + s * s * tt
        yy = s * s * rr + c * c * tt
        xy = c * s * (rr - tt)
        return np.stack([np.stack([xx, xy], axis=-1), np.stack([xy, yy], axis=-1)], axis=-2)

    def single_robot_determinant(self, distance_m: float) -> float:
        """Determinant of one robot's observation covariance at ``distance_m`` (m^4)."""
        radial, tangential = self.std(np.asarray(distance_m))
        return float((radial * tangential) ** 2)


def sample_observation(
    rng: np.random.Generator, target: NDArray[np.float64], covariance: NDArray[np.float64]
) -> NDArray[np.float64]:
    """Draw a noisy position ``(2,)`` from ``N(target, covariance)`` with the env's generator."""
    chol = np.linalg.cholesky(covariance)
    return np.asarray(target, dtype=np.float64) + chol @ rng.standard_normal(2)
