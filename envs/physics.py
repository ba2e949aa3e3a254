"""The pymunk world: omni robots, the ball, walls, moving obstacles, contacts, line of sight.

This is the only module of the project that imports pymunk. Each robot is a dynamic disc driven
through a kinematic *control body* by a PivotJoint and a GearJoint with finite ``max_force``
(pymunk's ``tank.py`` pattern): the wheels ask for a velocity, and walls, mates and the ball push
back with real contact forces, so nothing tunnels. pymunk reacts to a contact once the shapes
overlap, so a robot hitting a wall at top speed sinks in by at most one substep of travel
(1.8 m/s x 10 ms = 1.8 cm) before it is pushed back out; at rest against a wall it overlaps by
about the collision slop (1 mm). A scripted ball follows its path the same way,
with a weaker drive. Contacts are counted by kind through ``Space.on_collision`` callbacks.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import pymunk
from numpy.typing import NDArray
from pymunk._chipmunk import ffi as _ffi
from pymunk._chipmunk import lib as _chipmunk

from envs.config import EnvConfig
from envs.scenario import (
    BOUNDARY_THICKNESS_M,
    Disc,
    MovingObstacle,
    Polygon,
    Scenario,
    Wall,
)

ROBOT_TYPE, OBSTACLE_TYPE, TARGET_TYPE = 1, 2, 3
ROBOT_CATEGORY, OBSTACLE_CATEGORY, TARGET_CATEGORY = 0b001, 0b010, 0b100
CONTACT_KINDS: tuple[str, ...] = ("robot_obstacle", "robot_robot", "robot_target")

# The substep loop and the line-of-sight queries are the env's hot path. pymunk wraps every
# chipmunk call in Python (a typing mixin's __setattr__, asserts, a Vec2d per read, Space.step's
# bookkeeping for bodies added or removed during a step, which this world never does), so they
# call chipmunk through pymunk's own cffi module: the same C functions with the same arguments,
# at a third of the cost. Everything else goes through pymunk's public API.
_get_position = _chipmunk.cpBodyGetPosition
_get_velocity = _chipmunk.cpBodyGetVelocity
_get_angle = _chipmunk.cpBodyGetAngle
_get_angular_velocity = _chipmunk.cpBodyGetAngularVelocity
_set_velocity = _chipmunk.cpBodySetVelocity
_set_angular_velocity = _chipmunk.cpBodySetAngularVelocity
_space_step = _chipmunk.cpSpaceStep
_segment_query_first = _chipmunk.cpSpaceSegmentQueryFirst


@dataclass
class _Mover:
    """A scripted kinematic disc and where it is on its path."""

    spec: MovingObstacle
    body: pymunk.Body
    next_index: int = 1
    direction: int = 1


class World:
    """The physical scene of one episode; rebuilt at every reset for determinism."""

    def __init__(
        self,
        scenario: Scenario,
        config: EnvConfig,
        robot_xy: NDArray[np.float64],
        robot_theta: NDArray[np.float64],
        extra_discs: tuple[Disc, ...],
        rng: np.random.Generator,
    ) -> None:
        self.scenario = scenario
        self.config = config
        self.model = config.robot.model
        self.rng = rng
        self.n_robots = len(robot_xy)
        self.substep_s = config.control_period_s / config.physics_substeps
        self._lag_alpha = 1.0 - math.exp(-self.substep_s / self.model.lag_tau_s)
        self._half_field = np.array([scenario.field_width_m / 2, scenario.field_height_m / 2])

        space = pymunk.Space()
        space.iterations = config.solver_iterations
        space.collision_slop = 1e-3
        space.gravity = (0.0, 0.0)
        self.space = space

        self._build_static(scenario, extra_discs)
        self._build_robots(scenario, config, robot_xy, robot_theta)
        self._build_target(scenario, config)
        self._movers = [self._build_mover(spec) for spec in scenario.moving_obstacles]
        self._space_handle = space._space
        self._robot_handles = [body._body for body in self.robot_bodies]
        self._control_handles = [body._body for body in self.control_bodies]
        self._target_handle = self.target_body._body
        self._target_control_handle = (
            None if self.target_control is None else self.target_control._body
        )
        # cffi structs for the queries, built once; the struct views need their owners alive.
        self._query_filter_owners = [
            _ffi.new("cpShapeFilter *", tuple(shape_filter)) for shape_filter in self._query_filters
        ]
        self._query_filter_structs = [owner[0] for owner in self._query_filter_owners]
        self._rolling_slowdown = config.target.rolling_deceleration_mps2 * self.substep_s

        static = scenario.static_capsules()
        extra = np.array([d.capsules()[0] for d in extra_discs]).reshape(-1, 5)
        self._static_capsules = np.concatenate([static, extra], axis=0)
        self._mover_radii = np.array([m.spec.radius_m for m in self._movers])
        self.capsules = np.zeros((len(self._static_capsules) + len(self._movers), 5))
        self.capsule_velocity = np.zeros((len(self.capsules), 2))
        self.capsules[: len(self._static_capsules)] = self._static_capsules

        self.command = np.zeros((self.n_robots, 3))
        self.lagged_command = np.zeros((self.n_robots, 3))
        self._touching: set[tuple[int, int, int]] = set()
        self.contacts = np.zeros((self.n_robots, 3), dtype=np.int64)
        self.time_s = 0.0
        self.step_count = 0
        for kind, pair in enumerate(
            ((ROBOT_TYPE, OBSTACLE_TYPE), (ROBOT_TYPE, ROBOT_TYPE), (ROBOT_TYPE, TARGET_TYPE))
        ):
            space.on_collision(*pair, pre_solve=self._on_touch, data=kind)
        self._read_state()

    # -- construction ------------------------------------------------------------------------

    def _obstacle_filter(self) -> pymunk.ShapeFilter:
        return pymunk.ShapeFilter(categories=OBSTACLE_CATEGORY)

    def _add_static(self, shape: pymunk.Shape) -> None:
        shape.collision_type = OBSTACLE_TYPE
        shape.filter = self._obstacle_filter()
        shape.friction = 0.5
        shape.elasticity = 0.5
        self.space.add(shape)

    def _build_static(self, scenario: Scenario, extra_discs: tuple[Disc, ...]) -> None:
        body = self.space.static_body
        for obstacle in (*scenario.obstacles, *extra_discs):
            if isinstance(obstacle, Wall):
                self._add_static(
                    pymunk.Segment(body, obstacle.a, obstacle.b, obstacle.thickness_m / 2)
                )
            elif isinstance(obstacle, Disc):
                self._add_static(pymunk.Circle(body, obstacle.radius_m, obstacle.center))
            elif isinstance(obstacle, Polygon):
                self._add_static(pymunk.Poly(body, list(obstacle.vertices)))
        for ax, ay, bx, by, radius in scenario.boundary_capsules():
            self._add_static(pymunk.Segment(body, (ax, ay), (bx, by), radius))

    def _build_robots(
        self,
        scenario: Scenario,
        config: EnvConfig,
        robot_xy: NDArray[np.float64],
        robot_theta: NDArray[np.float64],
    ) -> None:
        radius = scenario.robot_radius_m
        mass = config.robot.mass_kg
        self.robot_bodies: list[pymunk.Body] = []
        self.control_bodies: list[pymunk.Body] = []
        self._robot_shape_index: dict[pymunk.Shape, int] = {}
        self._query_filters: list[pymunk.ShapeFilter] = []
        occluders = OBSTACLE_CATEGORY | (ROBOT_CATEGORY if config.sensor.robots_occlude else 0)
        for i, (xy, theta) in enumerate(zip(robot_xy, robot_theta, strict=True)):
            body = pymunk.Body(mass, pymunk.moment_for_circle(mass, 0.0, radius))
            body.position = (float(xy[0]), float(xy[1]))
            body.angle = float(theta)
            shape = pymunk.Circle(body, radius)
            shape.collision_type = ROBOT_TYPE
            shape.friction = config.robot.friction
            shape.elasticity = 0.2
            # A group per robot lets its own line-of-sight query skip its own body.
            shape.filter = pymunk.ShapeFilter(group=i + 1, categories=ROBOT_CATEGORY)
            control = pymunk.Body(body_type=pymunk.Body.KINEMATIC)
            control.position = body.position
            control.angle = body.angle
            pivot = pymunk.PivotJoint(control, body, (0.0, 0.0), (0.0, 0.0))
            pivot.max_bias = 0.0
            pivot.max_force = config.robot.drive_max_force_n
            gear = pymunk.GearJoint(control, body, 0.0, 1.0)
            gear.max_bias = 0.0
            gear.max_force = config.robot.drive_max_torque_nm
            self.space.add(body, shape, control, pivot, gear)
            self.robot_bodies.append(body)
            self.control_bodies.append(control)
            self._robot_shape_index[shape] = i
            self._query_filters.append(pymunk.ShapeFilter(group=i + 1, mask=occluders))

    def _build_target(self, scenario: Scenario, config: EnvConfig) -> None:
        radius = scenario.target_radius_m
        mass = config.target.mass_kg
        body = pymunk.Body(mass, pymunk.moment_for_circle(mass, 0.0, radius))
        body.position = scenario.target_start
        shape = pymunk.Circle(body, radius)
        shape.collision_type = TARGET_TYPE
        shape.filter = pymunk.ShapeFilter(categories=TARGET_CATEGORY)
        shape.elasticity = config.target.elasticity
        shape.friction = 0.3
        self.space.add(body, shape)
        self.target_body = body
        motion = scenario.target_motion
        self._target_kind = motion.kind
        self._waypoint_index = 0
        self._desired_target_velocity = np.asarray(motion.velocity_mps, dtype=np.float64)
        self.target_control: pymunk.Body | None = None
        if motion.kind in ("constant_velocity", "waypoints", "random_walk"):
            control = pymunk.Body(body_type=pymunk.Body.KINEMATIC)
            control.position = body.position
            pivot = pymunk.PivotJoint(control, body, (0.0, 0.0), (0.0, 0.0))
            pivot.max_bias = 0.0
            pivot.max_force = config.target.scripted_max_force_n
            self.space.add(control, pivot)
            self.target_control = control
        if motion.kind in ("kicked", "constant_velocity", "random_walk"):
            body.velocity = motion.velocity_mps

    def _build_mover(self, spec: MovingObstacle) -> _Mover:
        body = pymunk.Body(body_type=pymunk.Body.KINEMATIC)
        body.position = spec.path[0]
        shape = pymunk.Circle(body, spec.radius_m)
        shape.collision_type = OBSTACLE_TYPE
        shape.filter = self._obstacle_filter()
        shape.friction = 0.5
        self.space.add(body, shape)
        return _Mover(spec=spec, body=body, next_index=1 if len(spec.path) > 1 else 0)

    # -- contacts ----------------------------------------------------------------------------

    def _on_touch(self, arbiter: pymunk.Arbiter, space: pymunk.Space, kind: int) -> None:
        a, b = arbiter.shapes
        i = self._robot_shape_index[a]
        other = id(b)
        self._touching.add((i, kind, other))
        if kind == 1:
            self._touching.add((self._robot_shape_index[b], kind, id(a)))

    # -- stepping ----------------------------------------------------------------------------

    def step(self, commands: NDArray[np.float64]) -> None:
        """Advance one control period under robot-frame ``commands`` ``(N, 3)`` (physical units)."""
        self.command = self.model.saturate_rows(commands)
        self._touching.clear()
        self._update_target_plan()
        alpha, substep_s = self._lag_alpha, self.substep_s
        space = self._space_handle
        get_angle, set_velocity, set_angular_velocity = (
            _get_angle,
            _set_velocity,
            _set_angular_velocity,
        )
        cos, sin = math.cos, math.sin
        # Per robot: its body, its control body, the command and the lagged command.
        drives = [
            [body, control, *command, *lagged]
            for body, control, command, lagged in zip(
                self._robot_handles,
                self._control_handles,
                self.command.tolist(),
                self.lagged_command.tolist(),
                strict=True,
            )
        ]
        target_control = self._target_control_handle
        if target_control is not None:
            desired = tuple(self._desired_target_velocity)
        for _ in range(self.config.physics_substeps):
            for drive in drives:
                body, control, u, un, uw, v, vn, w = drive
                # As numpy's lagged += alpha * (command - lagged), one entry at a time.
                v += alpha * (u - v)
                vn += alpha * (un - vn)
                w += alpha * (uw - w)
                drive[5:8] = v, vn, w
                angle = get_angle(body)
                c, s = cos(angle), sin(angle)
                set_velocity(control, (c * v - s * vn, s * v + c * vn))
                set_angular_velocity(control, w)
            if target_control is not None:
                set_velocity(target_control, desired)
            else:
                self._roll_target()
            for mover in self._movers:
                self._drive_mover(mover)
            _space_step(space, substep_s)
        self.lagged_command = np.array([drive[5:8] for drive in drives])
        self.step_count += 1
        self.time_s = self.step_count * self.config.control_period_s
        self.contacts[:] = 0
        for i, kind, _ in self._touching:
            self.contacts[i, kind] += 1
        self._read_state()

    def _update_target_plan(self) -> None:
        """Once per control period: the scripted ball's desired velocity."""
        if self.target_control is None:
            return
        motion = self.scenario.target_motion
        position = self.target_xy
        if self._target_kind == "waypoints":
            goal = np.asarray(motion.waypoints[self._waypoint_index])
            delta = goal - position
            distance = float(np.hypot(*delta))
            if distance <= motion.speed_mps * self.config.control_period_s + 1e-9:
                self._waypoint_index = (self._waypoint_index + 1) % len(motion.waypoints)
                delta = np.asarray(motion.waypoints[self._waypoint_index]) - position
                distance = float(np.hypot(*delta))
            self._desired_target_velocity = (
                motion.speed_mps * delta / distance if distance > 1e-9 else np.zeros(2)
            )
        elif self._target_kind == "random_walk":
            velocity = self._desired_target_velocity + self.rng.normal(
                0.0, motion.accel_std_mps2 * self.config.control_period_s, size=2
            )
            speed = float(np.hypot(*velocity))
            if speed > motion.max_speed_mps:
                velocity *= motion.max_speed_mps / speed
            self._desired_target_velocity = velocity
        if self._target_kind in ("constant_velocity", "random_walk"):
            # Bounce off the field edges (inside the boundary walls).
            limit = (
                self._half_field - BOUNDARY_THICKNESS_M / 2 - self.scenario.target_radius_m - 0.05
            )
            outward = (np.abs(position) >= limit) & (
                np.sign(position) == np.sign(self._desired_target_velocity)
            )
            self._desired_target_velocity = np.where(
                outward, -self._desired_target_velocity, self._desired_target_velocity
            )

    def _roll_target(self) -> None:
        """Floor friction on a free ball, as pymunk's ``velocity * (slowed / speed)``."""
        body = self._target_handle
        velocity = _get_velocity(body)
        x, y = velocity.x, velocity.y
        speed = math.sqrt(x**2 + y**2)
        if speed > 0.0:
            scale = max(0.0, speed - self._rolling_slowdown) / speed
            _set_velocity(body, (x * scale, y * scale))
        spin = _get_angular_velocity(body)
        if spin != 0.0:
            _set_angular_velocity(body, 0.9 * spin)

    def _drive_mover(self, mover: _Mover) -> None:
        spec = mover.spec
        position = np.array(mover.body.position)
        goal = np.asarray(spec.path[mover.next_index])
        delta = goal - position
        distance = float(np.hypot(*delta))
        if distance <= spec.speed_mps * self.substep_s + 1e-9 and len(spec.path) > 1:
            if spec.mode == "loop":
                mover.next_index = (mover.next_index + 1) % len(spec.path)
            else:
                if not 0 <= mover.next_index + mover.direction < len(spec.path):
                    mover.direction = -mover.direction
                mover.next_index += mover.direction
            delta = np.asarray(spec.path[mover.next_index]) - position
            distance = float(np.hypot(*delta))
        velocity = spec.speed_mps * delta / distance if distance > 1e-9 else np.zeros(2)
        _set_velocity(mover.body._body, (float(velocity[0]), float(velocity[1])))

    def _read_state(self) -> None:
        pose = []
        velocity = []
        for body in self._robot_handles:
            p, v = _get_position(body), _get_velocity(body)
            pose.append((p.x, p.y, _get_angle(body)))
            velocity.append((v.x, v.y, _get_angular_velocity(body)))
        self.robot_pose = np.array(pose)
        self.robot_velocity = np.array(velocity)
        p, v = _get_position(self._target_handle), _get_velocity(self._target_handle)
        self.target_xy = np.array((p.x, p.y))
        self.target_velocity = np.array((v.x, v.y))
        start = len(self._static_capsules)
        for k, mover in enumerate(self._movers):
            x, y = mover.body.position
            self.capsules[start + k] = (x, y, x, y, self._mover_radii[k])
            self.capsule_velocity[start + k] = tuple(mover.body.velocity)

    # -- perception queries ------------------------------------------------------------------

    def line_of_sight(self, candidates: NDArray[np.bool_]) -> NDArray[np.bool_]:
        """Which robots see the target's centre from their own centre, unobstructed.

        Args:
            candidates: ``(N,)`` the robots to query (the others are reported as not seeing).
        """
        space, filters = self._space_handle, self._query_filter_structs
        target = (float(self.target_xy[0]), float(self.target_xy[1]))
        seen = [
            query and not _segment_query_first(space, (x, y), target, 0.0, shape_filter, _ffi.NULL)
            for query, (x, y, _), shape_filter in zip(
                candidates.tolist(), self.robot_pose.tolist(), filters, strict=True
            )
        ]
        return np.array(seen, dtype=bool)
