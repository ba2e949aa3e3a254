"""Configuration of the environment: frozen dataclasses with units, validated on construction.

Every tunable number of the world, the sensors, the RTDB, the CTE and the reward is a field
here; the env takes one :class:`EnvConfig` and nothing else. Nested sections can be replaced
with :func:`dataclasses.replace` or set from the command line through tyro.
"""

from __future__ import annotations

from dataclasses import dataclass, field

from envs.cost import CostParams
from envs.kinematics import OmniModel
from envs.sensing import NoiseModel
from envs.validation import require, require_positive


def _boolean(owner: object, *names: str) -> None:
    for name in names:
        require(owner, name, type(getattr(owner, name)) is bool, "True or False")


@dataclass(frozen=True, kw_only=True)
class RobotConfig:
    """The robots' body and drive."""

    model: OmniModel = field(default_factory=OmniModel)
    """Wheel layout, wheel-speed limit, lag and command bounds."""
    mass_kg: float = 25.0
    """Body mass (kg)."""
    drive_max_force_n: float = 2500.0
    """Largest force the wheels can exert on the body (N): what a wall or a mate pushes against."""
    drive_max_torque_nm: float = 600.0
    """Largest torque the wheels can exert on the body (N m)."""
    friction: float = 0.5
    """Coulomb friction coefficient of the body shell against other shapes."""

    def __post_init__(self) -> None:
        require_positive(self, "mass_kg", "drive_max_force_n", "drive_max_torque_nm")
        require(self, "model", isinstance(self.model, OmniModel), "an OmniModel")
        require(self, "friction", lambda v: v >= 0, "non-negative")


@dataclass(frozen=True, kw_only=True)
class TargetConfig:
    """The ball."""

    mass_kg: float = 0.45
    """Ball mass (kg)."""
    rolling_deceleration_mps2: float = 0.4
    """Deceleration of a free ball by floor friction (m/s^2)."""
    elasticity: float = 0.6
    """Restitution of the ball against robots and walls, in [0, 1]."""
    scripted_max_force_n: float = 50.0
    """Force available to keep a scripted ball on its path when something pushes it (N)."""

    def __post_init__(self) -> None:
        require_positive(self, "mass_kg", "scripted_max_force_n")
        require(self, "rolling_deceleration_mps2", lambda v: v >= 0, "non-negative")
        require(self, "elasticity", lambda v: 0.0 <= v <= 1.0, "in [0, 1]")


@dataclass(frozen=True, kw_only=True)
class SensorConfig:
    """The omnidirectional camera."""

    range_m: float = 5.0
    """Camera range: the target is not seen beyond it (m)."""
    robots_occlude: bool = True
    """Whether other robots block the line of sight, as walls do."""
    noise: NoiseModel = field(default_factory=NoiseModel)
    """Distance-dependent, line-of-sight-aligned Gaussian noise."""
    noise_enabled: bool = True
    """Draw noise on observations; off gives exact observations (tests, debugging)."""

    def __post_init__(self) -> None:
        require_positive(self, "range_m")
        _boolean(self, "robots_occlude", "noise_enabled")
        require(self, "noise", isinstance(self.noise, NoiseModel), "a NoiseModel")


@dataclass(frozen=True, kw_only=True)
class RTDBConfig:
    """The real-time database robots share their state and observations through."""

    latency_steps: int = 1
    """Control periods between a robot publishing and its mates reading (0: same step)."""
    drop_probability: float = 0.0
    """Probability that one message from one robot to one mate is lost, in [0, 1)."""

    def __post_init__(self) -> None:
        require(
            self,
            "latency_steps",
            type(self.latency_steps) is int and self.latency_steps >= 0,
            "a non-negative integer",
        )
        require(self, "drop_probability", lambda v: 0.0 <= v < 1.0, "in [0, 1)")


CTE_LINEAR_ALGEBRA = ("lapack", "closed_form")
"""The values of :attr:`CTEConfig.linear_algebra`."""


@dataclass(frozen=True, kw_only=True)
class CTEConfig:
    """The cooperative target estimator: a constant-velocity Kalman filter per robot."""

    process_accel_std_mps2: float = 0.5
    """White-acceleration process noise of the target (m/s^2)."""
    initial_velocity_std_mps: float = 1.0
    """Velocity standard deviation when a track starts (m/s)."""
    max_position_variance_m2: float = 25.0
    """Cap on the position variance while the target is unseen (m^2)."""
    gate_sigma: float = 6.0
    """Mahalanobis gate: observations farther than this are rejected as outliers."""
    reacquire_after_s: float = 0.3
    """A track that has fused no measurement for this long restarts from the measurements its
    gate rejects, as a new track (s; ``target_tracking_v3``'s filter; inf: never, v1's and
    v2's). Without it a track that a turn or a bounce of the target has carried beyond the gate
    rejects every later measurement and drifts on its old velocity while the target is in plain
    sight."""
    linear_algebra: str = "closed_form"
    """How each filter inverts and multiplies its 2x2 and 4x4 matrices: ``"closed_form"``
    (Gauss-Jordan elimination and plain loops, ``target_tracking_v3``'s and v2's) or
    ``"lapack"`` (LAPACK and BLAS, ``target_tracking_v1``'s): the same quantities to about 1e-15
    relative, not to the bit; the closed form is several times faster on these sizes
    (:mod:`envs.cte`)."""

    def __post_init__(self) -> None:
        require_positive(
            self,
            "process_accel_std_mps2",
            "initial_velocity_std_mps",
            "max_position_variance_m2",
            "gate_sigma",
        )
        require(
            self,
            "reacquire_after_s",
            isinstance(self.reacquire_after_s, int | float)
            and not isinstance(self.reacquire_after_s, bool)
            and self.reacquire_after_s > 0,
            "a positive number or inf",
        )
        require(
            self,
            "linear_algebra",
            self.linear_algebra in CTE_LINEAR_ALGEBRA,
            f"one of {CTE_LINEAR_ALGEBRA}",
        )

    @property
    def closed_form(self) -> bool:
        """Whether the filters use the closed form (:attr:`linear_algebra`), as the compiled
        fusion takes it."""
        return self.linear_algebra == "closed_form"


@dataclass(frozen=True, kw_only=True)
class RewardConfig:
    """Reward: minus the normalised stage cost of eq. (1), minus a contact penalty."""

    cost: CostParams = field(default_factory=CostParams)
    """Weights and distances of the stage cost (shared with the NMPFC's defaults)."""
    cost_scale: float = 1000.0
    """The stage cost is divided by this before it becomes the reward."""
    contact_penalty: float = 1.0
    """Reward subtracted per contact of the robot in a step."""
    terminate_on_contact: bool = False
    """End a robot's episode (terminated) at its first contact."""

    def __post_init__(self) -> None:
        require_positive(self, "cost_scale")
        require(self, "contact_penalty", lambda v: v >= 0, "non-negative")
        _boolean(self, "terminate_on_contact")
        require(self, "cost", isinstance(self.cost, CostParams), "a CostParams")


@dataclass(frozen=True, kw_only=True)
class PhysicsConfig:
    """The pymunk world's contact and damping constants (:mod:`envs.physics`).

    The defaults are the values the env has always used, so the default world is unchanged.
    """

    collision_slop_m: float = 1e-3
    """Overlap pymunk allows between shapes before it pushes them apart (m)."""
    obstacle_friction: float = 0.5
    """Coulomb friction of walls, discs, polygons, the boundary and moving obstacles."""
    obstacle_elasticity: float = 0.5
    """Restitution of the static obstacles and the boundary, in [0, 1]."""
    moving_obstacle_elasticity: float = 0.0
    """Restitution of the moving obstacles, in [0, 1]."""
    robot_elasticity: float = 0.2
    """Restitution of the robots' shells, in [0, 1]."""
    target_friction: float = 0.3
    """Coulomb friction of the ball against other shapes."""
    target_spin_retention: float = 0.9
    """Share of a free ball's spin kept per physics substep, in (0, 1]. Per substep, so the
    ball's spin decays faster with more ``EnvConfig.physics_substeps``; set
    :attr:`target_spin_retention_per_s` for a decay that does not depend on them."""
    target_spin_retention_per_s: float | None = None
    """Share of a free ball's spin kept per second, in (0, 1]; replaces
    :attr:`target_spin_retention` (the per-substep factor becomes this to the power of the
    substep in seconds). None keeps the per-substep factor."""
    target_bounce_margin_m: float = 0.05
    """Clearance from the boundary walls at which a scripted ball (constant velocity, random
    walk) turns back (m)."""

    def __post_init__(self) -> None:
        require_positive(self, "collision_slop_m")
        for name in ("obstacle_friction", "target_friction"):
            require(self, name, lambda v: v >= 0, "non-negative")
        for name in ("obstacle_elasticity", "moving_obstacle_elasticity", "robot_elasticity"):
            require(self, name, lambda v: 0.0 <= v <= 1.0, "in [0, 1]")
        require(self, "target_spin_retention", lambda v: 0.0 < v <= 1.0, "in (0, 1]")
        if self.target_spin_retention_per_s is not None:
            require(self, "target_spin_retention_per_s", lambda v: 0.0 < v <= 1.0, "in (0, 1]")
        require(self, "target_bounce_margin_m", lambda v: v >= 0, "non-negative")

    def spin_retention_per_substep(self, substep_s: float) -> float:
        """The factor a free ball's spin is multiplied by in one substep of ``substep_s``."""
        if self.target_spin_retention_per_s is None:
            return float(self.target_spin_retention)
        return float(self.target_spin_retention_per_s**substep_s)


@dataclass(frozen=True, kw_only=True)
class EnvConfig:
    """Everything the environment can be tuned by."""

    control_period_s: float = 0.04
    """Time between two actions: 40 ms, the real robots' 25 Hz vision loop (s)."""
    physics_substeps: int = 4
    """pymunk steps per control period."""
    solver_iterations: int = 10
    """pymunk constraint solver iterations per substep."""
    max_team_size: int = 8
    """Team size the observation is padded to (mate slots are max_team_size - 1)."""
    max_obstacles_observed: int = 8
    """Nearest obstacle capsules (walls, discs, polygon edges, boundary) in the observation."""
    max_obstacles_in_state: int = 32
    """Capsule slots of the global state (``env.state()``): every capsule of the world must fit."""
    max_time_since_seen_s: float = 30.0
    """Cap on the time-since-seen entry of the observation (s)."""
    robot: RobotConfig = field(default_factory=RobotConfig)
    target: TargetConfig = field(default_factory=TargetConfig)
    sensor: SensorConfig = field(default_factory=SensorConfig)
    rtdb: RTDBConfig = field(default_factory=RTDBConfig)
    cte: CTEConfig = field(default_factory=CTEConfig)
    reward: RewardConfig = field(default_factory=RewardConfig)
    physics: PhysicsConfig = field(default_factory=PhysicsConfig)
    """Contact and damping constants of the pymunk world."""

    def __post_init__(self) -> None:
        require_positive(self, "control_period_s", "max_time_since_seen_s")
        for name in (
            "physics_substeps",
            "solver_iterations",
            "max_team_size",
            "max_obstacles_observed",
            "max_obstacles_in_state",
        ):
            value = getattr(self, name)
            require(self, name, type(value) is int and value >= 1, "an integer of at least 1")
        for name, kind in (
            ("robot", RobotConfig),
            ("target", TargetConfig),
            ("sensor", SensorConfig),
            ("rtdb", RTDBConfig),
            ("cte", CTEConfig),
            ("reward", RewardConfig),
            ("physics", PhysicsConfig),
        ):
            require(self, name, isinstance(getattr(self, name), kind), f"a {kind.__name__}")
