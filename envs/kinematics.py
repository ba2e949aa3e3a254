"""Kinematics of the 3-wheel omnidirectional platform, shared by the world and the predictor.

The command ``U = [v, vn, w]`` is the robot-frame forward speed (m/s), normal (sideways) speed
(m/s) and angular speed (rad/s). Each wheel's rim speed is ``-sin(a_i) v + cos(a_i) vn + L w``
for a wheel at angle ``a_i`` around the centre at distance ``L``. Wheel-speed saturation scales
the whole command down so its direction is kept, and a first-order lag with time constant
``tau`` stands for the wheels' 100 Hz PID loop.

:func:`integrate` integrates the model exactly as the pymunk world does: the same substeps, the
lag applied per substep as a recursion, and pymunk's integration order (each substep first moves
the body with the velocity the constraint solver gave it in the previous substep, rotated by the
heading it had when that velocity was set, then solves the new velocity). It is compiled for
one robot and one plan and inlined into the callers' loops (the NMPFC's predictor runs it over
robots x candidates).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from functools import cached_property
from typing import Any, NamedTuple

import numpy as np
from numba import njit
from numpy.typing import NDArray

from envs.validation import is_real_number, require_positive


def _is_triple(value: object) -> bool:
    return isinstance(value, tuple | list) and len(value) == 3 and all(map(is_real_number, value))


@dataclass(frozen=True, kw_only=True)
class OmniModel:
    """Geometry and actuator limits of the omni platform."""

    wheel_angles_rad: tuple[float, float, float] = (np.pi / 3.0, np.pi, -np.pi / 3.0)
    """Angle of each wheel around the robot centre, measured from the forward axis (rad)."""
    wheel_base_m: float = 0.2
    """Distance L from the centre to each wheel (m)."""
    max_wheel_speed_mps: float = 1.8
    """Rim speed at which a wheel saturates (m/s)."""
    lag_tau_s: float = 0.1
    """Time constant of the first-order lag standing for the wheel PID loop (s)."""
    control_lower: tuple[float, float, float] = (-1.5, -1.5, -3.0)
    """Lower bounds of [v (m/s), vn (m/s), w (rad/s)] that action -1 maps to."""
    control_upper: tuple[float, float, float] = (1.5, 1.5, 3.0)
    """Upper bounds of [v (m/s), vn (m/s), w (rad/s)] that action +1 maps to."""
    wheel_jacobian: NDArray[np.float64] = field(init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        require_positive(self, "wheel_base_m", "max_wheel_speed_mps", "lag_tau_s")
        for name in ("wheel_angles_rad", "control_lower", "control_upper"):
            if not _is_triple(getattr(self, name)):
                raise ValueError(
                    f"OmniModel.{name} must be three finite numbers, got {getattr(self, name)!r}"
                )
        if not np.all(np.asarray(self.control_lower) < np.asarray(self.control_upper)):
            raise ValueError("OmniModel.control_lower must be below control_upper in every entry")
        a = np.asarray(self.wheel_angles_rad, dtype=np.float64)
        jac = np.stack([-np.sin(a), np.cos(a), np.full(3, self.wheel_base_m)], axis=1)
        if abs(np.linalg.det(jac)) < 1e-6:
            raise ValueError("OmniModel.wheel_angles_rad give a singular wheel layout")
        object.__setattr__(self, "wheel_jacobian", jac)

    @cached_property
    def top_speed_mps(self) -> float:
        """An upper bound on the body's translational speed under any command (m/s).

        The saturated command is a box point scaled towards zero until no wheel exceeds its
        limit, so its speed is bounded both by the box's farthest corner and by the farthest
        corner of the set of wheel speeds within the limit, mapped back to a command.
        """
        corners = np.array(np.meshgrid(*[(-1.0, 1.0)] * 3)).reshape(3, -1).T
        box = np.where(corners < 0, self.lower, self.upper)
        wheels = self.command_from_wheels(corners * self.max_wheel_speed_mps)
        return float(
            min(np.hypot(box[:, 0], box[:, 1]).max(), np.hypot(wheels[:, 0], wheels[:, 1]).max())
        )

    @cached_property
    def inverse_wheel_jacobian(self) -> NDArray[np.float64]:
        return np.asarray(np.linalg.inv(self.wheel_jacobian), dtype=np.float64)

    @cached_property
    def lower(self) -> NDArray[np.float64]:
        return np.asarray(self.control_lower, dtype=np.float64)

    @cached_property
    def upper(self) -> NDArray[np.float64]:
        return np.asarray(self.control_upper, dtype=np.float64)

    def wheel_speeds(self, command: NDArray[np.float64]) -> NDArray[np.float64]:
        """Inverse kinematics: robot-frame commands ``(..., 3)`` to wheel rim speeds."""
        return np.asarray(command) @ self.wheel_jacobian.T

    def command_from_wheels(self, wheel_speeds: NDArray[np.float64]) -> NDArray[np.float64]:
        """Forward kinematics: wheel rim speeds ``(..., 3)`` to robot-frame commands."""
        return np.asarray(wheel_speeds) @ self.inverse_wheel_jacobian.T

    def saturate(self, command: NDArray[np.float64]) -> NDArray[np.float64]:
        """Clip to the command box, then scale the command so no wheel exceeds its limit;
        ``command`` is ``(..., 3)``."""
        command = np.asarray(command, dtype=np.float64)
        return self.saturate_rows(command.reshape(-1, 3)).reshape(command.shape)

    @cached_property
    def limits(self) -> WheelLimits:
        """The command box and the wheel limit, as compiled code reads them."""
        return WheelLimits(self.lower, self.upper, self.wheel_jacobian, self.max_wheel_speed_mps)

    def saturate_rows(self, command: NDArray[np.float64]) -> NDArray[np.float64]:
        """:meth:`saturate` of an ``(N, 3)`` batch (the world's, every control period)."""
        out = np.empty((len(command), 3))
        _saturate_rows(np.asarray(command, dtype=np.float64), out, *self.limits)
        return out

    def action_to_command(self, action: NDArray[np.float64]) -> NDArray[np.float64]:
        """Map normalised actions in ``[-1, 1]`` to physical commands (no clipping)."""
        return self.lower + (np.asarray(action) + 1.0) * 0.5 * (self.upper - self.lower)

    def action_rows_to_command(
        self, action: NDArray[np.float64], keep: NDArray[np.bool_]
    ) -> NDArray[np.float64]:
        """:meth:`action_to_command` of a small ``(N, 3)`` batch in a compiled loop; rows where
        ``keep`` is false are zero."""
        out = np.empty((len(action), 3))
        _action_rows_to_command(np.asarray(action, dtype=np.float64), keep, out, *self.limits)
        return out

    def command_to_action(self, command: NDArray[np.float64]) -> NDArray[np.float64]:
        """Inverse of :meth:`action_to_command`."""
        return 2.0 * (np.asarray(command) - self.lower) / (self.upper - self.lower) - 1.0


# error_model="numpy" here and below, as in envs.cost.terms: inf or NaN instead of raising,
# so callers' compiled code can inline these functions.
@njit(cache=True, error_model="numpy")
def _clip(value: float, low: float, high: float) -> float:  # pragma: no cover - compiled
    # Comparisons with NaN are false, so NaN passes through as it does in np.clip.
    return low if value < low else (high if value > high else value)


class WheelLimits(NamedTuple):
    """What saturating a command and mapping an action read of an :class:`OmniModel`."""

    lower: NDArray[np.float64]  # (3,) the command that action -1 maps to
    upper: NDArray[np.float64]  # (3,) the command that action +1 maps to
    wheel_jacobian: NDArray[np.float64]  # (3, 3) command to wheel rim speeds
    max_wheel_speed_mps: float


@njit(cache=True, error_model="numpy")
def _saturated(
    command: NDArray[np.float64], limits: WheelLimits
) -> tuple[float, float, float]:  # pragma: no cover - compiled
    """:meth:`OmniModel.saturate` of one command ``(3,)``."""
    lower, upper, wheel_jacobian = limits.lower, limits.upper, limits.wheel_jacobian
    max_wheel_speed_mps = limits.max_wheel_speed_mps
    v = _clip(command[0], lower[0], upper[0])
    vn = _clip(command[1], lower[1], upper[1])
    w = _clip(command[2], lower[2], upper[2])
    peak = max(
        abs(wheel_jacobian[0, 0] * v + wheel_jacobian[0, 1] * vn + wheel_jacobian[0, 2] * w),
        abs(wheel_jacobian[1, 0] * v + wheel_jacobian[1, 1] * vn + wheel_jacobian[1, 2] * w),
        abs(wheel_jacobian[2, 0] * v + wheel_jacobian[2, 1] * vn + wheel_jacobian[2, 2] * w),
    )
    # A NaN peak fails the test and makes the whole command NaN; the floor keeps the untaken
    # branch free of a division by zero, which the compiler may evaluate anyway.
    scale = 1.0 if peak <= max_wheel_speed_mps else max_wheel_speed_mps / max(peak, 1e-12)
    return v * scale, vn * scale, w * scale


# The rows kernels take the WheelLimits fields as separate arguments and rebuild the tuple
# inside: numba types a NamedTuple argument field by field in Python on every call, arrays in C.


@njit(cache=True, error_model="numpy")
def _saturate_rows(
    command: NDArray[np.float64], out: NDArray[np.float64], *limits: Any
) -> None:  # pragma: no cover - compiled
    """:func:`_saturated` of every row of ``command`` ``(N, 3)`` into ``out``; ``limits`` are the
    fields of :class:`WheelLimits`."""
    wheel_limits = WheelLimits(*limits)
    for i in range(command.shape[0]):
        out[i, 0], out[i, 1], out[i, 2] = _saturated(command[i], wheel_limits)


@njit(cache=True, error_model="numpy")
def _action_rows_to_command(
    action: NDArray[np.float64], keep: NDArray[np.bool_], out: NDArray[np.float64], *limits: Any
) -> None:  # pragma: no cover - compiled
    """:meth:`OmniModel.action_rows_to_command` into ``out``; ``limits`` are the fields of
    :class:`WheelLimits`."""
    lower, upper = limits[0], limits[1]
    for i in range(action.shape[0]):
        for k in range(3):
            # The operations of OmniModel.action_to_command, in its order.
            out[i, k] = (
                lower[k] + (action[i, k] + 1.0) * 0.5 * (upper[k] - lower[k]) if keep[i] else 0.0
            )


@dataclass(frozen=True)
class RolloutPlan:
    """Horizon layout of :func:`integrate`: steps, substeps and the lag per substep."""

    n_steps: int
    n_controls: int
    substeps: int
    substep_s: float
    step_control: NDArray[np.int64]
    """``(n_steps,)`` which control each step applies; the last is held after ``n_controls``."""
    lag_alpha: float
    """Fraction of the gap to the command the lag closes per substep, as in the world."""

    @classmethod
    def build(
        cls, model: OmniModel, n_steps: int, n_controls: int, control_period_s: float, substeps: int
    ) -> RolloutPlan:
        if n_steps < 1 or n_controls < 1 or substeps < 1:
            raise ValueError("RolloutPlan needs n_steps, n_controls and substeps of at least 1")
        h = control_period_s / substeps
        step_control = np.minimum(np.arange(n_steps), n_controls - 1).astype(np.int64)
        # The same expression as the world's lag, so both round alike.
        lag_alpha = 1.0 - math.exp(-h / model.lag_tau_s)
        return cls(n_steps, n_controls, substeps, h, step_control, lag_alpha)


class RolloutConstants(NamedTuple):
    """A plan and a model as the numbers :func:`integrate` takes."""

    step_control: NDArray[np.int64]
    substeps: int
    lag_alpha: float
    substep_s: float
    lower: NDArray[np.float64]
    upper: NDArray[np.float64]
    wheel_jacobian: NDArray[np.float64]
    max_wheel_speed_mps: float

    @classmethod
    def build(cls, plan: RolloutPlan, model: OmniModel) -> RolloutConstants:
        return cls(plan.step_control, plan.substeps, plan.lag_alpha, plan.substep_s, *model.limits)


RolloutState = tuple[float, float, float, float, float, float]
"""``(x, y, theta, v, vn, w)``: the pose (world frame) and the lagged robot-frame velocity."""


@njit(cache=True, error_model="numpy", inline="always")
def _rollout_start(
    pose: NDArray[np.float64], body_velocity: NDArray[np.float64], constants: RolloutConstants
) -> tuple[WheelLimits, RolloutState]:  # pragma: no cover - compiled
    """The wheel limits of ``constants`` and the state a rollout starts from."""
    limits = WheelLimits(
        constants.lower, constants.upper, constants.wheel_jacobian, constants.max_wheel_speed_mps
    )
    return limits, (pose[0], pose[1], pose[2], body_velocity[0], body_velocity[1], body_velocity[2])


@njit(cache=True, error_model="numpy", inline="always")
def _substep(
    state: RolloutState,
    command: tuple[float, float, float],
    c: float,
    s: float,
    h: float,
    alpha: float,
) -> RolloutState:  # pragma: no cover - compiled
    """One substep of ``h`` seconds: pymunk (Chipmunk) first moves the body with the velocity
    solved in the previous substep, which the world set rotated by the heading it had then
    (``c, s`` its cosine and sine), then the lag moves the velocity ``alpha`` of the way
    towards the saturated ``command``, set at this substep's starting heading."""
    x, y, theta, v, vn, w = state
    u, un, uw = command
    return (
        x + h * (c * v - s * vn),
        y + h * (s * v + c * vn),
        theta + h * w,
        v + alpha * (u - v),
        vn + alpha * (un - vn),
        w + alpha * (uw - w),
    )


# Inlined by numba: a call would copy the constants tuple for every rollout.
@njit(cache=True, error_model="numpy", inline="always")
def integrate(
    pose: NDArray[np.float64],
    body_velocity: NDArray[np.float64],
    controls: NDArray[np.float64],
    constants: RolloutConstants,
    poses: NDArray[np.float64],
    velocities: NDArray[np.float64],
) -> None:  # pragma: no cover - compiled
    """Predict the poses (world frame) and robot-frame velocities at the end of each control
    period, ``(n_steps, 3)`` each, of one robot from ``pose`` ``[x, y, theta]`` and lagged
    body velocity ``[v, vn, w]`` under one plan ``(Nc, 3)``, the last control held after ``Nc``;
    for compiled callers (the NMPFC's predictor)."""
    step_control, h, alpha = constants.step_control, constants.substep_s, constants.lag_alpha
    limits, state = _rollout_start(pose, body_velocity, constants)
    # The current velocity was set at the current heading (the world sets it every substep).
    set_at = state[2]
    command = (0.0, 0.0, 0.0)
    for k in range(step_control.shape[0]):
        if k == 0 or step_control[k] != step_control[k - 1]:
            command = _saturated(controls[step_control[k]], limits)
        for _ in range(constants.substeps):
            c, s = math.cos(set_at), math.sin(set_at)
            set_at = state[2]
            state = _substep(state, command, c, s, h, alpha)
        poses[k, 0], poses[k, 1], poses[k, 2] = state[0], state[1], state[2]
        velocities[k, 0], velocities[k, 1], velocities[k, 2] = state[3], state[4], state[5]


@njit(cache=True, error_model="numpy", inline="always")
def _saturated_jacobian(
    command: NDArray[np.float64], limits: WheelLimits, out: NDArray[np.float64]
) -> tuple[float, float, float]:  # pragma: no cover - compiled
    """:func:`_saturated` of one command ``(3,)`` and its Jacobian ``(3, 3)`` into ``out``.

    The clip passes a component's derivative inside the box and on its bounds (the one-sided
    derivative from inside, the side a solver on the same box moves to) and stops it beyond;
    the wheel scale ``M / peak`` adds the derivative of the peak wheel's speed where it acts.
    """
    lower, upper, jacobian = limits.lower, limits.upper, limits.wheel_jacobian
    v = _clip(command[0], lower[0], upper[0])
    vn = _clip(command[1], lower[1], upper[1])
    w = _clip(command[2], lower[2], upper[2])
    passes = (
        1.0 if lower[0] <= command[0] <= upper[0] else 0.0,
        1.0 if lower[1] <= command[1] <= upper[1] else 0.0,
        1.0 if lower[2] <= command[2] <= upper[2] else 0.0,
    )
    peak = -1.0
    wheel = 0
    for i in range(3):
        speed = abs(jacobian[i, 0] * v + jacobian[i, 1] * vn + jacobian[i, 2] * w)
        if speed > peak:
            peak, wheel = speed, i
    if peak <= limits.max_wheel_speed_mps:
        for j in range(3):
            for m in range(3):
                out[j, m] = passes[m] if j == m else 0.0
        return v, vn, w
    peak = max(peak, 1e-12)
    scale = limits.max_wheel_speed_mps / peak
    signed = jacobian[wheel, 0] * v + jacobian[wheel, 1] * vn + jacobian[wheel, 2] * w
    # d scale / dq_m = -scale / peak * sign * J[wheel, m]; d(q_j scale)/dq_m by the product rule.
    factor = -scale / peak * (1.0 if signed > 0 else -1.0)
    clipped = (v, vn, w)
    for j in range(3):
        for m in range(3):
            own = scale if j == m else 0.0
            out[j, m] = (own + clipped[j] * factor * jacobian[wheel, m]) * passes[m]
    return v * scale, vn * scale, w * scale


@njit(cache=True, error_model="numpy", inline="always")
def integrate_tangents(
    pose: NDArray[np.float64],
    body_velocity: NDArray[np.float64],
    controls: NDArray[np.float64],
    constants: RolloutConstants,
    poses: NDArray[np.float64],
    tangents: NDArray[np.float64],
    work: NDArray[np.float64],
) -> None:  # pragma: no cover - compiled
    """:func:`integrate`'s poses ``(n_steps, 3)`` and their derivatives ``(n_steps, 3, 3 Nc)``
    with respect to the flat plan ``controls.ravel()`` (forward mode, the same recursion);
    ``work`` ``(10, 3 Nc)`` is scratch space.

    The derivative of the wheel saturation is taken where it is differentiable: a clipped
    component passes none, and at a tie of two peak wheels the first one counts.
    """
    step_control, h, alpha = constants.step_control, constants.substep_s, constants.lag_alpha
    limits, state = _rollout_start(pose, body_velocity, constants)
    n = controls.shape[0] * 3
    set_at = state[2]
    # Tangents of x, y, theta, v, vn, w and of the heading the velocity was set at; then the
    # saturation's Jacobian.
    work[:7] = 0.0
    dx, dy, dtheta, dv, dvn, dw, dset = (
        work[0],
        work[1],
        work[2],
        work[3],
        work[4],
        work[5],
        work[6],
    )
    jacobian = work[7:10, :3]
    command = (0.0, 0.0, 0.0)
    block = 0
    for k in range(step_control.shape[0]):
        if k == 0 or step_control[k] != step_control[k - 1]:
            block = step_control[k]
            command = _saturated_jacobian(controls[block], limits, jacobian)
        for _ in range(constants.substeps):
            c, s = math.cos(set_at), math.sin(set_at)
            v, vn = state[3], state[4]
            for j in range(n):
                dc, ds = -s * dset[j], c * dset[j]
                dx[j] += h * (dc * v + c * dv[j] - ds * vn - s * dvn[j])
                dy[j] += h * (ds * v + s * dv[j] + dc * vn + c * dvn[j])
                dset[j] = dtheta[j]
                dtheta[j] += h * dw[j]
                dv[j] -= alpha * dv[j]
                dvn[j] -= alpha * dvn[j]
                dw[j] -= alpha * dw[j]
            for m in range(3):
                j = 3 * block + m
                dv[j] += alpha * jacobian[0, m]
                dvn[j] += alpha * jacobian[1, m]
                dw[j] += alpha * jacobian[2, m]
            set_at = state[2]
            state = _substep(state, command, c, s, h, alpha)
        poses[k, 0], poses[k, 1], poses[k, 2] = state[0], state[1], state[2]
        for j in range(n):
            tangents[k, 0, j] = dx[j]
            tangents[k, 1, j] = dy[j]
            tangents[k, 2, j] = dtheta[j]
