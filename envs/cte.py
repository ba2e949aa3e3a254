"""The cooperative target estimator (CTE): one constant-velocity Kalman filter per robot.

Each robot's filter tracks the target state ``[x, y, vx, vy]`` and fuses, every control period,
its own observation (if its camera sees the target) and the observations received from mates
through the RTDB. All of a period's measurements are fused at once in information form, which
for independent measurements equals sequential Kalman updates. A received observation is
``age`` seconds old: it is moved forward by the filter's velocity estimate before fusion (a
first-order out-of-sequence correction). Measurements beyond a Mahalanobis gate are rejected.
When nobody sees the target the estimate is only propagated and its covariance grows, up to a cap.
The filter arithmetic is compiled with numba (a handful of 2x2 and 4x4 products per robot).
"""

from __future__ import annotations

from typing import Any, NamedTuple

import numpy as np
from numba import njit
from numpy.typing import NDArray

from envs import lapack
from envs.config import CTEConfig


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
        self._numbers = filter_numbers(config, period_s)
        self.reset()

    def reset(self) -> None:
        n = self.n_robots
        self.known = np.zeros(n, dtype=bool)
        self.state = np.zeros((n, 4))
        self.covariance = np.tile(np.eye(4), (n, 1, 1))
        self.unseen_time_s = np.zeros(n)

    def fuse_team(self, predict: bool, measurements: TeamMeasurements) -> None:
        """Propagate every track one period (if asked), then fuse each robot's own observation
        and its mates' received ones, in one compiled call.

        ``predict`` is False for the first fusion after a reset, when no period has passed;
        ``measurements`` are the own readings and the received copies, ages included. A
        received observation ``age`` seconds old is moved forward by the track's velocity
        estimate before fusion; measurements beyond the Mahalanobis gate are not fused.
        """
        _predict_and_fuse(
            predict,
            self.track,
            self.model,
            tuple(measurements),
            self.config.closed_form,
        )

    @property
    def track(self) -> tuple[NDArray[np.bool_] | NDArray[np.float64], ...]:
        """``(known, state, covariance, unseen_time_s)``, the compiled code's view of the tracks."""
        return (self.known, self.state, self.covariance, self.unseen_time_s)

    @property
    def model(self) -> tuple[NDArray[np.float64], ...]:
        """``(transition, process, numbers)``: :func:`filter_numbers` and the two matrices."""
        return (self._transition, self._process, self._numbers)


class TeamMeasurements(NamedTuple):
    """What the team's filters fuse in one period: own readings and received copies."""

    own_observed: NDArray[np.bool_]
    """``(N,)`` which robots see the target now."""
    own_observation: NDArray[np.float64]
    """``(N, 2)`` their observations (m)."""
    own_covariance: NDArray[np.float64]
    """``(N, 2, 2)`` their covariances (m^2)."""
    own_time_s: float
    """The time now (s)."""
    received_valid: NDArray[np.bool_]
    """``(N, N)`` ``[reader, writer]``: a received observation to fuse."""
    received_observation: NDArray[np.float64]
    """``(N, N, 2)`` the received observations (m)."""
    received_covariance: NDArray[np.float64]
    """``(N, N, 2, 2)`` their covariances (m^2)."""
    received_time_s: NDArray[np.float64]
    """``(N, N)`` when they were published (s)."""


def filter_numbers(config: CTEConfig, period_s: float) -> NDArray[np.float64]:
    """``[max position variance, period, gate^2, initial velocity variance, re-acquisition
    time]``, the scalars of the compiled filter."""
    return np.array(
        [
            config.max_position_variance_m2,
            period_s,
            config.gate_sigma**2,
            config.initial_velocity_std_mps**2,
            config.reacquire_after_s,
        ]
    )


@njit(cache=True)
def _predict(track: Any, model: Any, algebra: Any) -> None:  # pragma: no cover - compiled
    """Propagate every track one period through the filter ``model`` (the tuples of
    :attr:`CooperativeTargetEstimator.track` and :attr:`~CooperativeTargetEstimator.model`),
    its position variance capped; ``algebra`` is the helpers' below."""
    _, state, covariance, _ = track
    transition, process, numbers = model
    max_position_variance = numbers[0]
    product = np.empty((4, 4))
    predicted = np.empty(4)
    for n in range(state.shape[0]):
        _multiply(transition, state[n], predicted, algebra)
        state[n] = predicted
        # F P F^T by hand: BLAS calls cost more than the arithmetic at this size.
        for i in range(4):
            for j in range(4):
                total = 0.0
                for k in range(4):
                    total += transition[i, k] * covariance[n, k, j]
                product[i, j] = total
        for i in range(4):
            for j in range(4):
                total = 0.0
                for k in range(4):
                    total += product[i, k] * transition[j, k]
                covariance[n, i, j] = total + process[i, j]
        # Cap the position variance: scaling the whole matrix keeps its correlations.
        largest = max(covariance[n, 0, 0], covariance[n, 1, 1])
        if largest > max_position_variance:
            covariance[n] *= max_position_variance / largest


@njit(cache=True)
def _update(
    track: Any,
    slots: Any,
    gate_sq: float,
    initial_velocity_var: float,
    reacquire_after_s: float,
    fused: NDArray[np.bool_],
    algebra: Any,
) -> None:  # pragma: no cover - compiled
    """Fuse the ``(valid, measurement, covariance, age_s)`` ``slots`` ``[reader, slot]`` into
    the ``track`` (``(known, state, covariance, unseen_time_s)``), marking ``fused`` those used.
    A track unfused for ``reacquire_after_s`` whose gate rejects every measurement restarts
    from them as a new track. ``algebra`` is the helpers' below."""
    known, state, covariance, unseen_time_s = track
    valid, measurement, measurement_covariance, age_s = slots
    # Column-major, as np.linalg.inv returns its result: the products below then make the
    # same BLAS calls, bit for bit, as on the arrays inv returns. Every buffer is allocated
    # once per call, not per robot or measurement.
    prior_info = np.empty((4, 4)).T
    prior_vec = np.empty(4)
    posterior = np.empty((4, 4)).T
    position_cov = np.empty((2, 2)).T
    r_inv = np.empty((2, 2)).T
    r_inv_z = np.empty(2)
    z = np.empty(2)
    innovation = np.empty(2)
    s_cov = np.empty((2, 2))
    info = np.empty((2, 2))
    info_vec = np.empty(2)
    work = np.empty((4, 4))
    # Readers often fuse the same measurement: a writer's publication reaches every mate, and
    # without latency it is the writer's own reading of this period. Its R^-1 and R^-1 z are
    # computed once and reused wherever R and z are the same bits (the same function of the
    # same input: the result does not change, only the number of library calls).
    seen_inputs = np.empty((valid.shape[0] * valid.shape[1], 6))
    seen_bits = seen_inputs.view(np.int64)
    seen_outputs = np.empty((seen_inputs.shape[0], 6))
    n_seen = 0
    key = np.empty(6)
    key_bits = key.view(np.int64)
    for n in range(state.shape[0]):
        info[:] = 0.0
        info_vec[:] = 0.0
        count = 0
        # A lost track (unfused for reacquire_after_s, its gate rejecting every measurement)
        # starts again from what it rejected: a second pass fuses them as for a new track.
        for _ in range(2):
            rejected = 0
            for s in range(valid.shape[1]):
                if not valid[n, s]:
                    continue
                for k in range(2):
                    z[k] = measurement[n, s, k]
                    if known[n]:
                        z[k] += state[n, 2 + k] * age_s[n, s]
                r = measurement_covariance[n, s]
                if known[n]:
                    for i in range(2):
                        innovation[i] = z[i] - state[n, i]
                        for j in range(2):
                            s_cov[i, j] = r[i, j] + covariance[n, i, j]
                    if _beyond_gate(s_cov, innovation, gate_sq, algebra):
                        rejected += 1
                        continue
                key[0], key[1], key[2], key[3] = r[0, 0], r[0, 1], r[1, 0], r[1, 1]
                key[4], key[5] = z[0], z[1]
                match = -1
                for m in range(n_seen):
                    same = True
                    for k in range(6):
                        if seen_bits[m, k] != key_bits[k]:
                            same = False
                            break
                    if same:
                        match = m
                        break
                if match < 0:
                    _invert(r, r_inv, work, algebra)
                    _multiply(r_inv, z, r_inv_z, algebra)
                    seen_inputs[n_seen] = key
                    output = seen_outputs[n_seen]
                    output[0], output[1], output[2], output[3] = (
                        r_inv[0, 0],
                        r_inv[0, 1],
                        r_inv[1, 0],
                        r_inv[1, 1],
                    )
                    output[4], output[5] = r_inv_z[0], r_inv_z[1]
                    n_seen += 1
                else:
                    output = seen_outputs[match]
                    r_inv[0, 0], r_inv[0, 1] = output[0], output[1]
                    r_inv[1, 0], r_inv[1, 1] = output[2], output[3]
                    r_inv_z[0], r_inv_z[1] = output[4], output[5]
                info += r_inv
                info_vec += r_inv_z
                fused[n, s] = True
                count += 1
            if count > 0 or rejected == 0 or unseen_time_s[n] < reacquire_after_s:
                break
            known[n] = False
        if count == 0:
            continue
        if known[n]:
            _invert(covariance[n], prior_info, work, algebra)
            _multiply(prior_info, state[n], prior_vec, algebra)
            prior_info[0:2, 0:2] += info
            prior_vec[0:2] += info_vec
            _invert(prior_info, posterior, work, algebra)
            for i in range(4):
                for j in range(4):
                    covariance[n, i, j] = 0.5 * (posterior[i, j] + posterior[j, i])
            _multiply(posterior, prior_vec, state[n], algebra)
        else:
            # A new track starts at the fused position, velocity unknown.
            _invert(info, position_cov, work, algebra)
            _multiply(position_cov, info_vec, state[n, 0:2], algebra)
            state[n, 2:4] = 0.0
            covariance[n] = 0.0
            covariance[n, 0:2, 0:2] = position_cov
            covariance[n, 2, 2] = initial_velocity_var
            covariance[n, 3, 3] = initial_velocity_var
            known[n] = True
        unseen_time_s[n] = 0.0


@njit(cache=True)
def _predict_and_fuse(
    predict: bool, track: Any, model: Any, measurements: Any, closed_form: bool = False
) -> None:  # pragma: no cover - compiled
    """:meth:`CooperativeTargetEstimator.fuse_team` on the tuples ``track`` and ``model`` (its
    properties) and ``measurements`` (:class:`TeamMeasurements`' fields)."""
    _, state, _, unseen_time_s = track
    numbers = model[2]
    period_s = numbers[1]
    gate_sq, initial_velocity_var, reacquire_after_s = numbers[2], numbers[3], numbers[4]
    m = TeamMeasurements(*measurements)
    n = state.shape[0]
    algebra = (closed_form, lapack.workspace())
    if predict:
        _predict(track, model, algebra)
        for i in range(n):
            unseen_time_s[i] += period_s
    valid = np.empty((n, n), dtype=np.bool_)
    measurement = np.empty((n, n, 2))
    measurement_covariance = np.empty((n, n, 2, 2))
    age_s = np.empty((n, n))
    for reader in range(n):
        for slot in range(n):
            if slot == reader:
                valid[reader, slot] = m.own_observed[reader]
                measurement[reader, slot] = m.own_observation[reader]
                measurement_covariance[reader, slot] = m.own_covariance[reader]
                age_s[reader, slot] = 0.0
            else:
                valid[reader, slot] = m.received_valid[reader, slot]
                measurement[reader, slot] = m.received_observation[reader, slot]
                measurement_covariance[reader, slot] = m.received_covariance[reader, slot]
                age_s[reader, slot] = m.own_time_s - m.received_time_s[reader, slot]
    fused = np.zeros((n, n), dtype=np.bool_)
    _update(
        track,
        (valid, measurement, measurement_covariance, age_s),
        gate_sq,
        initial_velocity_var,
        reacquire_after_s,
        fused,
        algebra,
    )


# The filter's linear algebra, two ways. ``closed_form=False`` is the env's: LAPACK and BLAS
# (:mod:`envs.lapack`: the routines numpy's and numba's linalg call, without their per-call
# allocations), whose last bits depend on the library's kernels. ``closed_form=True`` is
# Gauss-Jordan elimination and plain loops, the same quantities without a library call each:
# several times faster on these 2x2 and 4x4 matrices, equal to about 1e-15 relative, not to
# the bit. :attr:`envs.config.CTEConfig.linear_algebra` chooses. The helpers below take it as
# ``algebra``, ``(closed_form, work)``: ``work`` is the library's :data:`envs.lapack.Workspace`,
# allocated once per fusion. They are inlined: a call would unpack the tuple on every product.


_GATE_MARGIN = 1e-6
"""Relative distance from the gate beyond which the closed-form Mahalanobis distance decides."""
_WELL_CONDITIONED = 1e-8
"""Smallest determinant of a 2x2 covariance, relative to the product of its diagonal, for which
the closed form decides: its condition number is then below about 4e8."""


@njit(cache=True, inline="always")
def _beyond_gate(
    covariance: NDArray[np.float64],
    deviation: NDArray[np.float64],
    gate_sq: float,
    algebra: Any,
) -> bool:  # pragma: no cover - compiled
    """Whether ``deviation^T covariance^-1 deviation > gate_sq`` (a measurement to reject).

    Only the decision leaves this function, so LAPACK's answer is kept without computing it
    every time: the closed form, whose error on a well-conditioned 2x2 matrix is a few
    rounding errors times its condition number, decides when it lies farther from the gate
    than :data:`_GATE_MARGIN` relative; near the gate, or on an ill-conditioned, non-finite or
    indefinite matrix (where LAPACK raises), LAPACK decides."""
    closed_form, work = algebra
    a, b = covariance[0, 0], covariance[0, 1]
    c, d = covariance[1, 0], covariance[1, 1]
    determinant = a * d - b * c
    x, y = deviation[0], deviation[1]
    quadratic = x * (d * x - b * y) + y * (a * y - c * x)
    if closed_form:
        return quadratic / determinant > gate_sq
    if determinant > _WELL_CONDITIONED * abs(a * d):
        estimate = quadratic / determinant
        if np.isfinite(estimate) and abs(estimate - gate_sq) > _GATE_MARGIN * (
            abs(estimate) + gate_sq
        ):
            return estimate > gate_sq
    return lapack.quadratic_form_of_inverse(covariance, deviation, work) > gate_sq


@njit(cache=True, inline="always")
def _invert(
    matrix: NDArray[np.float64],
    out: NDArray[np.float64],
    scratch: NDArray[np.float64],
    algebra: Any,
) -> None:  # pragma: no cover - compiled
    """``out = matrix^-1``; ``scratch`` is a buffer at least as large as ``matrix``."""
    closed_form, work = algebra
    if not closed_form:
        lapack.inverse(matrix, out, work)
        return
    size = matrix.shape[0]
    work = scratch[:size, :size]
    work[:] = matrix
    out[:] = 0.0
    for i in range(size):
        out[i, i] = 1.0
    for column in range(size):
        pivot = column
        for row in range(column + 1, size):
            if abs(work[row, column]) > abs(work[pivot, column]):
                pivot = row
        if pivot != column:
            for k in range(size):
                work[column, k], work[pivot, k] = work[pivot, k], work[column, k]
                out[column, k], out[pivot, k] = out[pivot, k], out[column, k]
        scale = 1.0 / work[column, column]
        for k in range(size):
            work[column, k] *= scale
            out[column, k] *= scale
        for row in range(size):
            if row != column:
                factor = work[row, column]
                if factor != 0.0:
                    for k in range(size):
                        work[row, k] -= factor * work[column, k]
                        out[row, k] -= factor * out[column, k]


@njit(cache=True, inline="always")
def _multiply(
    matrix: NDArray[np.float64], vector: NDArray[np.float64], out: NDArray[np.float64], algebra: Any
) -> None:  # pragma: no cover - compiled
    """``out = matrix @ vector``."""
    closed_form, work = algebra
    if not closed_form:
        lapack.multiply(matrix, vector, out, work)
        return
    for i in range(matrix.shape[0]):
        total = 0.0
        for k in range(matrix.shape[1]):
            total += matrix[i, k] * vector[k]
        out[i] = total
