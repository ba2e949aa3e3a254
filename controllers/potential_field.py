"""Classic artificial potential field (APF): the baseline the paper's NMPFC builds on.

The robot descends ``U = U_att + U_rep`` and turns its heading toward the target:

- attraction toward the ring at ``D_val`` around the target, ``U_att = k/2 (d - D_val)^2``;
- repulsion of eq. (2) from every mate and obstacle,
  ``U_rep = eta/2 (1/rho - 1/rho_0)^2`` for ``rho <= rho_0``, with ``rho`` the clearance between
  surfaces (mates) or from the robot's surface to the obstacle (eq. 3).

The velocity command is ``-grad U``, capped in speed, rotated into the robot frame; the angular
command is proportional to the heading error. It has no prediction and no coordination. With
``distance_path="geodesic"`` (the default) the distance ``d - D_val`` in ``U_att`` is the
planner's path length to the ring (:mod:`controllers.planning`, the same field as the NMPFC's),
so the attraction leads round the walls the robot observes instead of into them; with
``"straight"`` it is the classic field, which stops in front of a wall between robot and target.
With no target track, or a non-finite observation, it commands the stop.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any, Literal, cast

import numpy as np
from numpy.typing import NDArray

from controllers.planning import STATUS_OK as PLAN_OK
from controllers.planning import PlannerConfig, build_fields
from controllers.protocol import ACTION_SIZE, Policy, PredictCall, Prediction
from envs.cost import mate_clearance
from envs.geometry import capsule_clearance, wrap_angle
from envs.layout import ObservationLayout
from envs.plant import Plant
from envs.validation import require_positive

_GRADIENT_STEP_M = 1e-4
"""Spacing of the central differences that give the clearance gradients (m)."""


@dataclass(frozen=True, kw_only=True)
class PotentialFieldConfig:
    """Gains and distances of the potential field."""

    desired_distance_m: float = 1.0
    """D_val: radius of the ring around the target the robot is attracted to (m)."""
    attraction_gain_per_s: float = 2.0
    """k: speed command per metre off the ring (1/s)."""
    repulsion_gain: float = 0.05
    """eta of eq. (2) (m^3/s: the repulsive speed is eta (1/rho - 1/rho_0) / rho^2)."""
    mate_influence_m: float = 0.5
    """rho_0 for mates: clearance beyond which a mate does not repel (m)."""
    obstacle_influence_m: float = 0.5
    """rho_0 for obstacles: clearance beyond which an obstacle does not repel (m)."""
    min_clearance_m: float = 0.02
    """Clearance floor in eq. (2), so the repulsion stays finite in contact (m)."""
    max_speed_mps: float = 1.0
    """Cap on the commanded planar speed (m/s)."""
    heading_gain_per_s: float = 3.0
    """Angular speed command per radian of heading error (1/s)."""
    distance_path: Literal["geodesic", "straight"] = "geodesic"
    """How the attraction measures the way to the ring: the planner's path or straight."""
    planner: PlannerConfig = field(default_factory=PlannerConfig)
    """The distance field's grid and costs, for ``distance_path="geodesic"``."""

    def __post_init__(self) -> None:
        require_positive(
            self,
            "desired_distance_m",
            "attraction_gain_per_s",
            "mate_influence_m",
            "obstacle_influence_m",
            "min_clearance_m",
            "max_speed_mps",
            "heading_gain_per_s",
        )
        value = self.repulsion_gain
        if not isinstance(value, int | float) or not np.isfinite(value) or value < 0:
            raise ValueError(
                f"PotentialFieldConfig.repulsion_gain must be non-negative, got {value!r}"
            )
        if self.distance_path not in ("geodesic", "straight"):
            raise ValueError(
                "PotentialFieldConfig.distance_path must be 'geodesic' or 'straight', "
                f"got {self.distance_path!r}"
            )
        if not isinstance(self.planner, PlannerConfig):
            raise ValueError("PotentialFieldConfig.planner must be a PlannerConfig")


class PotentialField(Policy):
    """APF controller for one robot (or a batch of robots, row by row).

    Args:
        config: gains and distances.
        plant: the robots as the world runs them (radius, command bounds).
        layout: the observation layout of the environment.
    """

    def __init__(
        self, config: PotentialFieldConfig, plant: Plant, layout: ObservationLayout
    ) -> None:
        super().__init__(layout.size)
        if not isinstance(plant, Plant):
            raise ValueError(f"PotentialField needs a Plant, got {type(plant).__name__}")
        self.config = config
        self.plant = plant
        self.layout = layout
        step = _GRADIENT_STEP_M
        # Query points around the robot for the central differences: +x, -x, +y, -y.
        self._probes = np.array([[step, 0.0], [-step, 0.0], [0.0, step], [0.0, -step]])

    @classmethod
    def from_env(cls, env: Any, **overrides: Any) -> PotentialField:
        """A potential field for ``env``: its plant (:meth:`Plant.from_env`) and its D_val.

        Args:
            env: the environment (reads ``env.layout``, ``env.config``, ``env.scenario``).
            **overrides: :class:`PotentialFieldConfig` fields to set instead.
        """
        values: dict[str, Any] = {"desired_distance_m": env.config.reward.cost.desired_distance_m}
        values.update(overrides)
        return cls(PotentialFieldConfig(**values), Plant.from_env(env), env.layout)

    def _predict_batch(self, call: PredictCall) -> Prediction:
        """Memoryless and deterministic: the action of :meth:`commands`."""
        commands = self.commands(np.asarray(call.observations, dtype=np.float64))
        return self.plant.model.command_to_action(commands), None

    def commands(self, observations: NDArray[np.float64]) -> NDArray[np.float64]:
        """Robot-frame commands ``(B, 3)`` (physical units) for observations ``(B, size)``."""
        cfg = self.config
        finite = np.all(np.isfinite(observations), axis=1)
        fields = cast(
            dict[str, NDArray[np.float64]],
            self.layout.unpack(np.where(finite[:, None], observations, 0.0)),
        )
        target = fields["target_position"]
        distance = np.hypot(target[:, 0], target[:, 1])
        toward = target / np.maximum(distance, 1e-9)[:, None]
        velocity = (cfg.attraction_gain_per_s * (distance - cfg.desired_distance_m))[:, None]
        velocity = velocity * toward
        if cfg.distance_path == "geodesic":
            velocity = self._geodesic_attraction(fields, velocity, finite)
        velocity = velocity + self._repulsion(fields)
        speed = np.hypot(velocity[:, 0], velocity[:, 1])
        velocity *= np.minimum(1.0, cfg.max_speed_mps / np.maximum(speed, 1e-12))[:, None]

        cos_theta, sin_theta = fields["self_heading"][:, 0], fields["self_heading"][:, 1]
        heading = np.arctan2(sin_theta, cos_theta)
        bearing = np.arctan2(target[:, 1], target[:, 0])
        commands = np.stack(
            [
                cos_theta * velocity[:, 0] + sin_theta * velocity[:, 1],
                -sin_theta * velocity[:, 0] + cos_theta * velocity[:, 1],
                cfg.heading_gain_per_s * wrap_angle(bearing - heading),
            ],
            axis=1,
        )
        commands = np.clip(commands, self.plant.model.lower, self.plant.model.upper)
        go = finite & (fields["target_known"][:, 0] > 0.5)
        return np.where(go[:, None], commands, np.zeros(ACTION_SIZE))

    def _geodesic_attraction(
        self,
        fields: dict[str, NDArray[np.float64]],
        straight: NDArray[np.float64],
        finite: NDArray[np.bool_],
    ) -> NDArray[np.float64]:
        """``-k F grad F / |grad F|`` ``(B, 2)`` with ``F`` the planner's distance term, where a
        field was needed and reaches the robot; ``straight`` elsewhere."""
        cfg = self.config
        known = finite & (fields["target_known"][:, 0] > 0.5)
        probe = 2.0 * cfg.planner.resolution_m
        distances = build_fields(
            cfg.planner,
            fields["target_position"],
            fields["obstacle_capsule"],
            fields["obstacle_mask"] > 0.5,
            robot_radius_m=self.plant.robot_radius_m,
            desired_distance_m=cfg.desired_distance_m,
            reach_m=np.where(known, probe, -np.inf),
            mates_xy=fields["mate_position"],
            mates_velocity=fields["mate_velocity"],
            mate_mask=fields["mate_mask"] > 0.5,
        )
        planned = distances.status == PLAN_OK
        if not planned.any():
            return straight
        origin = np.zeros((len(planned), 1, 2))
        value = distances.value(origin)[:, 0]
        gradient = distances.gradient(origin[:, 0], step_m=0.5 * cfg.planner.resolution_m)
        norm = np.maximum(np.hypot(gradient[:, 0], gradient[:, 1]), 1e-9)
        geodesic = -(cfg.attraction_gain_per_s * value / norm)[:, None] * gradient
        return np.where(planned[:, None], geodesic, straight)

    def _repulsion(self, fields: dict[str, NDArray[np.float64]]) -> NDArray[np.float64]:
        """``-grad U_rep`` ``(B, 2)`` of eq. (2), summed over mates and obstacles (m/s)."""
        cfg = self.config
        n = fields["mate_mask"].shape[0]
        probes = np.broadcast_to(self._probes, (n, 4, 2))
        radius = self.plant.robot_radius_m
        mates = mate_clearance(np.zeros((n, 2)), fields["mate_position"], radius)
        mates_probed = mate_clearance(probes, fields["mate_position"][:, None], radius)
        obstacles = capsule_clearance(np.zeros((n, 2)), fields["obstacle_capsule"], radius)
        obstacles_probed = capsule_clearance(probes, fields["obstacle_capsule"][:, None], radius)
        push = self._push(mates, mates_probed, fields["mate_mask"] > 0.5, cfg.mate_influence_m)
        return push + self._push(
            obstacles, obstacles_probed, fields["obstacle_mask"] > 0.5, cfg.obstacle_influence_m
        )

    def _push(
        self,
        clearance: NDArray[np.float64],
        probed: NDArray[np.float64],
        mask: NDArray[np.bool_],
        influence_m: float,
    ) -> NDArray[np.float64]:
        """``-grad`` of eq. (2) ``(B, 2)`` from clearances now ``(B, K)`` and at the probes."""
        cfg = self.config
        # The clearance gradient by central differences keeps its direction even in overlap.
        gradient = np.stack([probed[:, 0] - probed[:, 1], probed[:, 2] - probed[:, 3]], axis=-1) / (
            2.0 * _GRADIENT_STEP_M
        )
        rho = np.maximum(clearance, cfg.min_clearance_m)
        # d U_rep / d rho = -eta (1/rho - 1/rho_0) / rho^2 inside the influence, else 0.
        magnitude = np.where(
            mask & (clearance <= influence_m),
            cfg.repulsion_gain * (1.0 / rho - 1.0 / influence_m) / rho**2,
            0.0,
        )
        return np.sum(magnitude[..., None] * gradient, axis=1)
