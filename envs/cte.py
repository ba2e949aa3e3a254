"""The cooperative target estimator (CTE): one constant-velocity Kalman filter per robot.

Each robot's filter tracks the target state ``[x, y, vx, vy]`` and fuses, every control period,
its own observation (if its camera sees the target) and the observations received from mates
through the RTDB. All of a period's measurements are fused at once in information form, which
for independent measurements equals sequential Kalman updates. A received observation is
``age`` seconds old: it is moved forward by the filter's velocity estimate before fusion (a
first-order out-of-sequence correction). Measurements beyond a Mahalanobis gate are rejected.
When nobody sees the target the estimate is only propagated and its covariance grows, up to a cap.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from envs.config import CTEConfig
from envs.geometry import inverse_2x2


class CooperativeTargetEstimator:
    """Kalman filters of all robots, batched on the first axis."""

    def __init__(self, n_robots: int, config: CTEConfig, period_s: float) -> None:
        self.config = config
        self.period_s = period_s
        self.n_robots = n_robots
        f = np.eye(4)
        f[0, 2] = f[1, 3] = period_s
        self._transition = f
        q = config.process_accel_std_mps2**2
        dt = period_s
        block = q * np.array([[dt**4 / 4, dt**3 / 2], [dt**3 / 2, dt**2]])
        process = np.zeros((4, 4))
        process[np.ix_([0, 2], [0, 2])] = block
        process[np.ix_([1, 3], [1, 3])] = block
        self._process = process
        self.reset()

    def reset(self) -> None:
        n = self.n_robots
        self.known = np.zeros(n, dtype=bool)
        self.state = np.zeros((n, 4))
        self.covariance = np.tile(np.eye(4), (n, 1, 1))
        self.unseen_time_s = np.zeros(n)

    def predict(self) -> None:
        """Propagate every track one control period."""
        f = self._transition
        self.state = self.state @ f.T
        growing = (
            self.covariance[:, 0, 0] + self.covariance[:, 1, 1]
            < 2 * self.config.max_position_variance_m2
        )
        self.covariance = f @ self.covariance @ f.T + growing[:, None, None] * self._process
        self.unseen_time_s += self.period_s

    def update(
        self,
        valid: NDArray[np.bool_],
        measurement: NDArray[np.float64],
        measurement_covariance: NDArray[np.float64],
        age_s: NDArray[np.float64],
    ) -> NDArray[np.bool_]:
        """Fuse each robot's measurements of this period.

        Args:
            valid: ``(N, S)`` which of the S measurement slots each robot has.
            measurement: ``(N, S, 2)`` observed target positions (m).
            measurement_covariance: ``(N, S, 2, 2)`` their covariances (m^2).
            age_s: ``(N, S)`` how old each measurement is (s).

        Returns:
            ``(N, S)`` the measurements that passed the gate and were fused.
        """
        shifted = (
            measurement + self.state[:, None, 2:4] * age_s[..., None] * self.known[:, None, None]
        )
        safe_cov = np.where(valid[..., None, None], measurement_covariance, np.eye(2))
        innovation = shifted - self.state[:, None, 0:2]
        innovation_cov = safe_cov + self.covariance[:, None, 0:2, 0:2]
        mahalanobis = np.einsum(
            "nsi,nsij,nsj->ns", innovation, inverse_2x2(innovation_cov), innovation
        )
        gated = valid & ((mahalanobis <= self.config.gate_sigma**2) | ~self.known[:, None])
        information = inverse_2x2(safe_cov) * gated[..., None, None]
        info_sum = information.sum(axis=1)
        info_vec = np.einsum("nsij,nsj->ni", information, shifted)
        has = gated.any(axis=1)

        # Robots without a track start one at the fused position, velocity unknown.
        start = has & ~self.known
        if np.any(start):
            position_cov = inverse_2x2(info_sum[start])
            self.state[start, 0:2] = np.einsum("nij,nj->ni", position_cov, info_vec[start])
            self.state[start, 2:4] = 0.0
            cov = np.zeros((int(start.sum()), 4, 4))
            cov[:, 0:2, 0:2] = position_cov
            cov[:, 2, 2] = cov[:, 3, 3] = self.config.initial_velocity_std_mps**2
            self.covariance[start] = cov
        fuse = has & self.known
        if np.any(fuse):
            prior_info = np.linalg.inv(self.covariance[fuse])
            prior_vec = np.einsum("nij,nj->ni", prior_info, self.state[fuse])
            prior_info[:, 0:2, 0:2] += info_sum[fuse]
            prior_vec[:, 0:2] += info_vec[fuse]
            posterior = np.linalg.inv(prior_info)
            self.covariance[fuse] = 0.5 * (posterior + np.swapaxes(posterior, 1, 2))
            self.state[fuse] = np.einsum("nij,nj->ni", posterior, prior_vec)
        self.known |= has
        self.unseen_time_s[has] = 0.0
        return gated
