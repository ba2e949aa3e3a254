"""Kinematics of the 3-wheel omnidirectional platform, shared by the world and the predictor.

The command ``U = [v, vn, w]`` is the robot-frame forward speed (m/s), normal (sideways) speed
(m/s) and angular speed (rad/s). Each wheel's rim speed is ``-sin(a_i) v + cos(a_i) vn + L w``
for a wheel at angle ``a_i`` around the centre at distance ``L``. Wheel-speed saturation scales
the whole command down so its direction is kept, and a first-order lag with time constant
``tau`` stands for the wheels' 100 Hz PID loop.

:func:`rollout` integrates the model exactly as the pymunk world does (the same substeps, the
lag applied per substep, semi-implicit Euler with the heading at the start of each substep),
closed-form over the horizon: no Python loop over steps, so the optimiser can call it on large
batches. The integration order is pymunk's: each substep first moves the body with the velocity
the constraint solver gave it in the previous substep, then solves the new velocity.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from functools import cached_property

import numpy as np
from numpy.typing import NDArray


def _validate_positive(owner: object, names: tuple[str, ...]) -> None:
    for name in names:
        value = getattr(owner, name)
        if not np.isfinite(value) or value <= 0:
            raise ValueError(
                f"{type(owner).__name__}.{name} must be a positive number, got {value!r}"
            )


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
        _validate_positive(self, ("wheel_base_m", "max_wheel_speed_mps", "lag_tau_s"))
        if len(self.wheel_angles_rad) != 3:
            raise ValueError("OmniModel.wheel_angles_rad must hold three angles")
        for name in ("control_lower", "control_upper"):
            if len(getattr(self, name)) != 3 or not np.all(np.isfinite(getattr(self, name))):
                raise ValueError(f"OmniModel.{name} must be three finite numbers")
        if not np.all(np.asarray(self.control_lower) < np.asarray(self.control_upper)):
            raise ValueError("OmniModel.control_lower must be below control_upper in every entry")
        a = np.asarray(self.wheel_angles_rad, dtype=np.float64)
        jac = np.stack([-np.sin(a), np.cos(a), np.full(3, self.wheel_base_m)], axis=1)
        if abs(np.linalg.det(jac)) < 1e-6:
            raise ValueError("OmniModel.wheel_angles_rad give a singular wheel layout")
        object.__setattr__(self, "wheel_jacobian", jac)

    @cached_property
    def inverse_wheel_jacobian(self) -> NDArray[np.float64]:
        return np.linalg.inv(self.wheel_jacobian)

    @cached_property
    def lower(self) -> NDArray[np.float64]:
        return np.asarray(self.control_lower, dtype=np.float64)

    @cached_property
    def upper(self) -> NDArray[np.float64]:
        return np.asarray(self.control_upper, dtype=np.float64)

    def wheel_speeds(self, command: NDArray[np.float64]) -> NDArray[np.float64]:
        """Inverse kinematics: robot-frame commands ``(..., 3)`` to wheel rim speeds ``(..., 3)``."""
        return np.asarray(command) @ self.wheel_jacobian.T

    def command_from_wheels(self, wheel_speeds: NDArray[np.float64]) -> NDArray[np.float64]:
        """Forward kinematics: wheel rim speeds ``(..., 3)`` to robot-frame commands."""
        return np.asarray(wheel_speeds) @ self.inverse_wheel_jacobian.T

    def saturate(self, command: NDArray[np.float64]) -> NDArray[np.float64]:
        """Clip to the command box, then scale the command so no wheel exceeds its limit."""
        clipped = np.clip(command, self.lower, self.upper)
        peak = np.max(np.abs(self.wheel_speeds(clipped)), axis=-1, keepdims=True)
        scale = np.minimum(1.0, self.max_wheel_speed_mps / np.maximum(peak, 1e-12))
        return clipped * scale

    def action_to_command(self, action: NDArray[np.float64]) -> NDArray[np.float64]:
        """Map normalised actions in ``[-1, 1]`` to physical commands (no clipping)."""
        return self.lower + (np.asarray(action) + 1.0) * 0.5 * (self.upper - self.lower)

    def command_to_action(self, command: NDArray[np.float64]) -> NDArray[np.float64]:
        """Inverse of :meth:`action_to_command`."""
        return 2.0 * (np.asarray(command) - self.lower) / (self.upper - self.lower) - 1.0


@dataclass(frozen=True)
class RolloutPlan:
    """Precomputed matrices for :func:`rollout` at one horizon and substep count."""

    n_steps: int
    n_controls: int
    substeps: int
    substep_s: float
    control_index: NDArray[np.intp]
    lag_weights: NDArray[np.float64]
    decay: NDArray[np.float64]

    @classmethod
    def build(
        cls, model: OmniModel, n_steps: int, n_controls: int, control_period_s: float, substeps: int
    ) -> RolloutPlan:
        if n_steps < 1 or n_controls < 1 or substeps < 1:
            raise ValueError("RolloutPlan needs n_steps, n_controls and substeps of at least 1")
        h = control_period_s / substeps
        total = n_steps * substeps
        a = float(np.exp(-h / model.lag_tau_s))
        s = np.arange(1, total + 1)
        control_index = np.minimum((s - 1) // substeps, n_controls - 1)
        diff = s[:, None] - s[None, :]
        lag_weights = np.where(diff >= 0, (1.0 - a) * a ** np.maximum(diff, 0), 0.0)
        decay = a**s
        return cls(n_steps, n_controls, substeps, h, control_index, lag_weights, decay)


def rollout(
    plan: RolloutPlan,
    model: OmniModel,
    pose: NDArray[np.float64],
    body_velocity: NDArray[np.float64],
    controls: NDArray[np.float64],
) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """Predict poses over the horizon for a batch of robots and control sequences.

    Args:
        plan: horizon layout from :meth:`RolloutPlan.build`.
        model: the omni platform.
        pose: ``(..., 3)`` current ``[x, y, theta]`` in the world frame.
        body_velocity: ``(..., 3)`` current lagged robot-frame velocity ``[v, vn, w]``.
        controls: ``(..., Nc, 3)`` robot-frame commands; the last is held after ``Nc``.

    Returns:
        ``(poses, velocities)``, each ``(..., n_steps, 3)``: the pose (world frame) and the
        robot-frame velocity at the end of each control period.
    """
    commands = model.saturate(controls)[..., plan.control_index, :]
    # Lag: v_s = a^s v_0 + sum_r (1 - a) a^(s - r) u_r, all substeps at once.
    velocity = plan.decay[:, None] * body_velocity[..., None, :] + np.einsum(
        "sr,...rk->...sk", plan.lag_weights, commands
    )
    h = plan.substep_s
    # pymunk (Chipmunk) integrates positions with the velocity of the previous substep before it
    # solves the new one, so substep s moves the robot by the command set at substep s - 1,
    # rotated by the heading at the time it was set; substep 1 moves by the current velocity.
    moving = np.concatenate([body_velocity[..., None, :], velocity[..., :-1, :]], axis=-2)
    heading = pose[..., None, 2] + h * np.cumsum(moving[..., 2], axis=-1)
    rotation = np.concatenate([pose[..., None, 2], pose[..., None, 2], heading[..., :-2]], axis=-1)[
        ..., : heading.shape[-1]
    ]
    c, s = np.cos(rotation), np.sin(rotation)
    vx = c * moving[..., 0] - s * moving[..., 1]
    vy = s * moving[..., 0] + c * moving[..., 1]
    x = pose[..., None, 0] + h * np.cumsum(vx, axis=-1)
    y = pose[..., None, 1] + h * np.cumsum(vy, axis=-1)
    ends = slice(plan.substeps - 1, None, plan.substeps)
    poses = np.stack([x[..., ends], y[..., ends], heading[..., ends]], axis=-1)
    return poses, velocity[..., ends, :]
