"""The plant: what a controller must know of the world it commands, built once from the env's
configuration.

:class:`EnvConfig` and :class:`Scenario` own the control period, the physics substeps, the robot
model, the camera noise and the robot radius; a controller takes them from a :class:`Plant`
(:meth:`Plant.of`, :meth:`Plant.from_env`) next to its own settings, as do-mpc's one model feeds
both its controller and its simulator. No controller declares a default for any of them, so a
controller cannot silently assume another world than the one it runs in.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

from envs.config import EnvConfig
from envs.kinematics import OmniModel
from envs.scenario import Scenario
from envs.sensing import NoiseModel
from envs.validation import require_integers, require_positive


@dataclass(frozen=True, kw_only=True)
class Plant:
    """The robots as the world runs them."""

    model: OmniModel
    """The omni platform: saturation, lag and command bounds (``EnvConfig.robot.model``)."""
    control_period_s: float
    """Time between two commands (s; ``EnvConfig.control_period_s``)."""
    physics_substeps: int
    """Integration substeps per control period (``EnvConfig.physics_substeps``)."""
    robot_radius_m: float
    """Robot radius (m; ``Scenario.robot_radius_m``)."""
    noise: NoiseModel
    """The camera's noise model (``EnvConfig.sensor.noise``)."""
    field_width_m: float
    """Width of the field, centred on the origin (m; ``Scenario.field_width_m``)."""
    field_height_m: float
    """Height of the field, centred on the origin (m; ``Scenario.field_height_m``)."""

    def __post_init__(self) -> None:
        if not isinstance(self.model, OmniModel):
            raise ValueError(f"Plant.model must be an OmniModel, got {type(self.model).__name__}")
        if not isinstance(self.noise, NoiseModel):
            raise ValueError(f"Plant.noise must be a NoiseModel, got {type(self.noise).__name__}")
        require_integers(self, ("physics_substeps",), 1)
        require_positive(
            self, "control_period_s", "robot_radius_m", "field_width_m", "field_height_m"
        )

    @classmethod
    def of(cls, config: EnvConfig, scenario: Scenario) -> Plant:
        """The plant of an environment built with ``config`` on ``scenario``."""
        return cls(
            model=config.robot.model,
            control_period_s=config.control_period_s,
            physics_substeps=config.physics_substeps,
            robot_radius_m=scenario.robot_radius_m,
            noise=config.sensor.noise,
            field_width_m=scenario.field_width_m,
            field_height_m=scenario.field_height_m,
        )

    @classmethod
    def from_env(cls, env: Any) -> Plant:
        """The plant of ``env`` (reads ``env.config`` and ``env.scenario``)."""
        return cls.of(env.config, env.scenario)
