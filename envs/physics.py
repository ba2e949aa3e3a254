"""The pymunk world: omni robots, the ball, walls, moving obstacles, contacts, line of sight.

This is the only module of the project that imports pymunk. Each robot is a dynamic disc driven
through a kinematic *control body* by a PivotJoint and a GearJoint with finite ``max_force``
(pymunk's ``tank.py`` pattern): the wheels ask for a velocity, and walls, mates and the ball push
back with real contact forces. pymunk reacts to a contact once the shapes overlap, so a body
hitting an obstacle sinks in by up to one substep of travel before it is pushed back out (at rest
against a wall a robot overlaps by about the collision slop, 1 mm); one that sinks past the
obstacle's middle is pushed out on the far side. :func:`substep_problem` therefore refuses any
configuration whose substep lets two bodies close by more than the thinnest obstacle, the robot
radius or the ball radius: with what it accepts, nothing tunnels. A scripted ball follows its
path the same way, with a weaker drive. Contacts are counted by kind in the pre-solve phase of
chipmunk's collision handlers, by a compiled callback (see "contacts" in :class:`WorldBatch`).

:class:`WorldBatch` steps many such worlds in one numba loop that calls chipmunk by address (see
"chipmunk from compiled code" below); :class:`envs.vector.BatchedTargetTracking` is built on it.
"""

from __future__ import annotations

import math
import platform
import sys
from dataclasses import dataclass
from typing import Any

import numpy as np
import pymunk
from llvmlite import ir
from numba import cfunc, njit, types
from numba.extending import intrinsic, overload
from numpy.typing import NDArray
from pymunk._chipmunk import ffi as _ffi
from pymunk._chipmunk import lib as _chipmunk

from envs.config import EnvConfig
from envs.info_keys import CONTACT_KINDS
from envs.kinematics import _action_rows_to_command, _saturate_rows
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
_CONTACT_PAIRS = {
    "robot_obstacle": (ROBOT_TYPE, OBSTACLE_TYPE),
    "robot_robot": (ROBOT_TYPE, ROBOT_TYPE),
    "robot_target": (ROBOT_TYPE, TARGET_TYPE),
}
"""The collision types of each of :data:`envs.info_keys.CONTACT_KINDS`."""


def substep_problem(scenario: Scenario, config: EnvConfig) -> str | None:
    """Why one physics substep of ``config`` is too long for ``scenario``, or ``None``.

    Two bodies close on each other by at most (fastest body + fastest moving obstacle) x
    substep in one substep. That must not exceed the thinnest obstacle (walls, discs, polygons,
    moving and random obstacles, the field boundary), the robot radius or the ball radius, so that
    no body can sink past the middle of what it hits. The fastest body is a robot at its
    command-and-wheel limit, a moving obstacle, or the ball: its scripted speed, or a robot or
    moving obstacle hitting it, which restitution at most doubles.
    """
    robot_mps = config.robot.model.top_speed_mps
    mover_mps = max((m.speed_mps for m in scenario.moving_obstacles), default=0.0)
    bounce = 1.0 + config.target.elasticity
    speeds = [
        (robot_mps, "a robot (EnvConfig.robot.model: control bounds and max_wheel_speed_mps)"),
        (mover_mps, "a moving obstacle (Scenario.moving_obstacles[].speed_mps)"),
        (
            bounce * max(robot_mps, mover_mps),
            "the ball struck by a robot or moving obstacle (x (1 + EnvConfig.target.elasticity))",
        ),
        (scenario.target_motion.top_speed_mps, "the ball's own motion (Scenario.target_motion)"),
    ]
    widths = [(BOUNDARY_THICKNESS_M, "the field boundary")]
    widths += [(o.thinnest_m, f"Scenario.obstacles[{i}]") for i, o in enumerate(scenario.obstacles)]
    widths += [
        (2.0 * m.radius_m, f"Scenario.moving_obstacles[{i}].radius_m")
        for i, m in enumerate(scenario.moving_obstacles)
    ]
    spec = scenario.random_obstacles
    if spec is not None and spec.count > 0:
        widths.append((2.0 * spec.radius_min_m, "Scenario.random_obstacles.radius_min_m"))
    if scenario.random_maze is not None:
        widths.append((scenario.random_maze.thickness_m, "Scenario.random_maze.thickness_m"))
    widths += [
        (scenario.robot_radius_m, "Scenario.robot_radius_m"),
        (scenario.target_radius_m, "Scenario.target_radius_m"),
    ]
    fastest_mps, fastest = max(speeds, key=lambda item: item[0])
    closing_mps = fastest_mps + mover_mps
    limit_m, thinnest = min(widths, key=lambda item: item[0])
    substep_s = config.control_period_s / config.physics_substeps
    if closing_mps * substep_s <= limit_m:
        return None
    needed = math.ceil(closing_mps * config.control_period_s / limit_m)
    return (
        f"EnvConfig.control_period_s / EnvConfig.physics_substeps = {config.control_period_s:g} "
        f"s / {config.physics_substeps} is a {substep_s:.4g} s substep, in which bodies can close "
        f"by {closing_mps * substep_s:.3g} m (the fastest, {fastest}, at {fastest_mps:.3g} m/s"
        f"{f', plus a moving obstacle at {mover_mps:.3g} m/s' if mover_mps else ''}): more than "
        f"{thinnest}, {limit_m:.3g} m across, so a body could pass through it. Use at least "
        f"{needed} physics substeps, a shorter control period or lower speeds."
    )


def _slot_property(name: str, doc: str) -> Any:
    """A read-only attribute of :class:`World`: a copy of its slot of the batch's ``name``."""
    return property(lambda world: world._slot_of(name), doc=doc + " A copy.")


@dataclass
class _Mover:
    """A scripted kinematic disc (where it is on its path is the batch's state)."""

    spec: MovingObstacle
    body: pymunk.Body


class World:
    """The physical scene of one episode; rebuilt at every reset for determinism."""

    def __init__(
        self,
        scenario: Scenario,
        config: EnvConfig,
        robot_xy: NDArray[np.float64],
        robot_theta: NDArray[np.float64],
        extra_discs: tuple[Disc | Wall, ...],
        rng: np.random.Generator,
    ) -> None:
        self.scenario = scenario
        self.config = config
        self.rng = rng
        self.n_robots = len(robot_xy)
        physics = config.physics

        space = pymunk.Space()
        space.iterations = config.solver_iterations
        space.collision_slop = physics.collision_slop_m
        space.gravity = (0.0, 0.0)
        self.space = space

        self._build_static(scenario, extra_discs)
        self._build_robots(scenario, config, robot_xy, robot_theta)
        self._build_target(scenario, config)
        self._movers = [self._build_mover(spec) for spec in scenario.moving_obstacles]

        static = scenario.static_capsules()
        extra = np.array([d.capsules()[0] for d in extra_discs]).reshape(-1, 5)
        self.static_capsules = np.concatenate([static, extra], axis=0)
        """``(K_static, 5)`` the capsules of the scenario's obstacles, the boundary and the random
        discs and maze walls of this episode (the moving obstacles' follow)."""
        self._batch: WorldBatch | None = None
        self._slot = 0

    # -- construction ------------------------------------------------------------------------

    def _obstacle_filter(self) -> pymunk.ShapeFilter:
        return pymunk.ShapeFilter(categories=OBSTACLE_CATEGORY)

    def _add_static(self, shape: pymunk.Shape) -> None:
        shape.collision_type = OBSTACLE_TYPE
        shape.filter = self._obstacle_filter()
        shape.friction = self.config.physics.obstacle_friction
        shape.elasticity = self.config.physics.obstacle_elasticity
        self.space.add(shape)

    def _build_static(self, scenario: Scenario, extra_discs: tuple[Disc | Wall, ...]) -> None:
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
        self.robot_shapes: list[pymunk.Shape] = []
        self._query_filters: list[pymunk.ShapeFilter] = []
        occluders = OBSTACLE_CATEGORY | (ROBOT_CATEGORY if config.sensor.robots_occlude else 0)
        for i, (xy, theta) in enumerate(zip(robot_xy, robot_theta, strict=True)):
            body = pymunk.Body(mass, pymunk.moment_for_circle(mass, 0.0, radius))
            body.position = (float(xy[0]), float(xy[1]))
            body.angle = float(theta)
            shape = pymunk.Circle(body, radius)
            shape.collision_type = ROBOT_TYPE
            shape.friction = config.robot.friction
            shape.elasticity = config.physics.robot_elasticity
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
            self.robot_shapes.append(shape)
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
        shape.friction = config.physics.target_friction
        self.space.add(body, shape)
        self.target_body = body
        motion = scenario.target_motion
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
        shape.friction = self.config.physics.obstacle_friction
        shape.elasticity = self.config.physics.moving_obstacle_elasticity
        self.space.add(body, shape)
        return _Mover(spec=spec, body=body)

    # -- the state, kept by the batch this world is installed in ----------------------------

    def _slot_of(self, name: str) -> NDArray[Any]:
        batch = self._batch
        if batch is None:
            raise RuntimeError("the world is not installed in a WorldBatch yet: nothing to read")
        return np.array(getattr(batch, name)[self._slot])

    robot_pose = _slot_property("robot_pose", "``(N, 3)`` x, y (m), heading (rad) of every robot.")
    robot_velocity = _slot_property(
        "robot_velocity", "``(N, 3)`` vx, vy (m/s, world), omega (rad/s) of every robot."
    )
    target_xy = _slot_property("target_xy", "``(2,)`` the ball's position (m).")
    target_velocity = _slot_property("target_velocity", "``(2,)`` the ball's velocity (m/s).")
    capsules = _slot_property(
        "capsules", "``(K, 5)`` every obstacle as a capsule, the moving ones where they are now."
    )
    capsule_velocity = _slot_property(
        "capsule_velocity", "``(K, 2)`` the capsules' velocities (m/s; zero for static ones)."
    )
    command = _slot_property(
        "command", "``(N, 3)`` the saturated robot-frame command of the last period."
    )
    contacts = _slot_property(
        "contacts", "``(N, 3)`` pairs touched in the last period, by kind (CONTACT_KINDS)."
    )

    @property
    def time_s(self) -> float:
        """Simulated time since the world was built (s)."""
        return float(self._slot_of("time_s"))

    def handles(self) -> WorldHandles:
        """Addresses of this world's chipmunk objects, for :class:`WorldBatch`'s compiled loop."""
        address = Chipmunk.address
        return WorldHandles(
            space=address(self.space),
            robots=[address(body) for body in self.robot_bodies],
            controls=[address(body) for body in self.control_bodies],
            robot_shapes=[Chipmunk.shape_address(shape) for shape in self.robot_shapes],
            target=address(self.target_body),
            target_control=0 if self.target_control is None else address(self.target_control),
            movers=[address(m.body) for m in self._movers],
            filters=[Chipmunk.filter_words(f) for f in self._query_filters],
        )


@dataclass
class WorldHandles:
    """Integer addresses of one world's chipmunk space, bodies and query filters."""

    space: int
    robots: list[int]
    controls: list[int]
    robot_shapes: list[int]
    target: int
    target_control: int
    """0 for a ball that is not scripted."""
    movers: list[int]
    filters: list[tuple[int, int]]
    """Per robot, its line-of-sight query filter as the two machine words chipmunk takes."""


class Chipmunk:
    """The one door under pymunk's public API: chipmunk's own objects, functions and structs.

    pymunk wraps every chipmunk call in Python (a typing mixin's ``__setattr__``, asserts, a
    ``Vec2d`` per read, ``Space.step``'s bookkeeping for bodies added or removed during a step,
    which these worlds never do). The substep loop and the line-of-sight queries are the env's
    hot path, so :class:`WorldBatch` calls the same C functions with the same arguments from
    compiled code, by address. Everything that reaches past pymunk's public API for that
    (``Space._space``, ``Body._body``, ``pymunk._chipmunk``) is here;
    ``tests/envs/test_chipmunk.py`` plays whole episodes through it and through pymunk's public
    ``Space.step`` and compares them, and checks :meth:`filter_words` against the C struct.
    """

    FUNCTIONS: tuple[str, ...] = (
        "cpBodyGetPosition",
        "cpBodyGetVelocity",
        "cpBodyGetAngle",
        "cpBodyGetAngularVelocity",
        "cpBodySetVelocity",
        "cpBodySetAngularVelocity",
        "cpSpaceStep",
        "cpSpaceSegmentQueryFirst",
    )
    """The C functions the compiled loop calls, in the order of :meth:`function_table`."""

    @staticmethod
    def address(thing: pymunk.Space | pymunk.Body) -> int:
        """The address of the ``cpSpace`` or ``cpBody`` behind a pymunk object."""
        handle = thing._space if isinstance(thing, pymunk.Space) else thing._body
        return int(_ffi.cast("uintptr_t", handle))

    @staticmethod
    def shape_address(shape: pymunk.Shape) -> int:
        """The address of the ``cpShape`` behind a pymunk shape."""
        return int(_ffi.cast("uintptr_t", shape._shape))

    @staticmethod
    def function_table() -> NDArray[np.uint64]:
        """Addresses of :attr:`FUNCTIONS` in this process (they move with ASLR, so they are
        passed to the cached kernels as data, never compiled in)."""
        return np.array(
            [int(_ffi.cast("uintptr_t", _ffi.addressof(_chipmunk, n))) for n in Chipmunk.FUNCTIONS],
            dtype=np.uint64,
        )

    @staticmethod
    def count_contacts(space: pymunk.Space, headers: list[int]) -> list[Any]:
        """Point the pre-solve phase of ``space``'s robot-obstacle, robot-robot and
        robot-target collision handlers (in :data:`envs.info_keys.CONTACT_KINDS` order) at the
        compiled :func:`_count_touch`, each with its header's address in ``headers`` as user
        data (what ``Space.on_collision`` does with a Python callback). Returns the handlers,
        for :meth:`stop_counting`."""
        callback = _ffi.cast("cpCollisionPreSolveFunc", _count_touch.address)
        handlers = []
        for name, header in zip(CONTACT_KINDS, headers, strict=True):
            handler = _chipmunk.cpSpaceAddCollisionHandler(space._space, *_CONTACT_PAIRS[name])
            handler.userData = _ffi.cast("void *", header)
            handler.preSolveFunc = callback
            handlers.append(handler)
        return handlers

    @staticmethod
    def stop_counting(handlers: list[Any]) -> None:
        """Give the handlers of :meth:`count_contacts` back pymunk's do-nothing pre-solve."""
        for handler in handlers:
            handler.preSolveFunc = _ffi.addressof(_chipmunk, "DoNothing")
            handler.userData = _ffi.NULL

    @staticmethod
    def arbiter_shape_offsets() -> tuple[int, int]:
        """Byte offsets of the two shapes in chipmunk's ``cpArbiter``."""
        return _ffi.offsetof("cpArbiter", "a"), _ffi.offsetof("cpArbiter", "b")

    @staticmethod
    def filter_words(shape_filter: pymunk.ShapeFilter) -> tuple[int, int]:
        """``cpShapeFilter`` as the two machine words the compiled query passes.

        The struct is ``{uintptr_t group; uint32 categories; uint32 mask}``: two 8-byte words,
        the second holding categories in its low half and mask in its high half
        (little-endian). pymunk's ``ShapeFilter`` NamedTuple lists the same fields in the same
        order; the test checks both against the C declaration.
        """
        group, categories, mask = shape_filter
        return int(group), int(categories) | (int(mask) << 32)


# -- chipmunk from compiled code ------------------------------------------------------------
#
# WorldBatch steps every world's space in one numba loop. numba cannot type pymunk's cffi
# functions (cpBody is opaque in its cdef and cpVect is passed by value), so the loop calls the
# same C functions through their addresses, declared with the LLVM types a C compiler gives
# them: a cpVect {double, double} returned as an LLVM struct and passed as two doubles, a
# cpShapeFilter as two 64-bit integers. That is how the System V x86-64 and AAPCS64 ABIs pass
# these structs; other ABIs (Windows x64 passes them by reference) are refused, and a probe at
# first use checks the calls against pymunk's own.

_GET_POSITION, _GET_VELOCITY, _GET_ANGLE, _GET_ANGULAR_VELOCITY = 0, 1, 2, 3
_SET_VELOCITY, _SET_ANGULAR_VELOCITY, _SPACE_STEP, _SEGMENT_QUERY_FIRST = 4, 5, 6, 7

_DOUBLE = ir.DoubleType()
_POINTER = ir.IntType(8).as_pointer()
_WORD = ir.IntType(64)


def compiled_chipmunk_supported() -> bool:
    """Whether this platform's C ABI passes cpVect and cpShapeFilter as the compiled loop
    declares them."""
    return sys.platform != "win32" and platform.machine().lower() in (
        "x86_64",
        "amd64",
        "aarch64",
        "arm64",
    )


def _function(builder: Any, address: Any, result: Any, arguments: list[Any]) -> Any:
    return builder.inttoptr(address, ir.FunctionType(result, arguments).as_pointer())


def _type_get_vect(typingctx: Any, function: Any, handle: Any) -> Any:
    signature = types.UniTuple(types.float64, 2)(types.uint64, types.uint64)

    def codegen(context: Any, builder: Any, sig: Any, args: Any) -> Any:
        callee = _function(builder, args[0], ir.LiteralStructType([_DOUBLE, _DOUBLE]), [_POINTER])
        result = builder.call(callee, [builder.inttoptr(args[1], _POINTER)])
        parts = [builder.extract_value(result, 0), builder.extract_value(result, 1)]
        return context.make_tuple(builder, sig.return_type, parts)

    return signature, codegen


_compiled_get_vect: Any = intrinsic(_type_get_vect)


def _type_get_double(typingctx: Any, function: Any, handle: Any) -> Any:
    signature = types.float64(types.uint64, types.uint64)

    def codegen(context: Any, builder: Any, sig: Any, args: Any) -> Any:
        callee = _function(builder, args[0], _DOUBLE, [_POINTER])
        return builder.call(callee, [builder.inttoptr(args[1], _POINTER)])

    return signature, codegen


_compiled_get_double: Any = intrinsic(_type_get_double)


def _type_set_vect(typingctx: Any, function: Any, handle: Any, x: Any, y: Any) -> Any:
    signature = types.void(types.uint64, types.uint64, types.float64, types.float64)

    def codegen(context: Any, builder: Any, sig: Any, args: Any) -> Any:
        callee = _function(builder, args[0], ir.VoidType(), [_POINTER, _DOUBLE, _DOUBLE])
        builder.call(callee, [builder.inttoptr(args[1], _POINTER), args[2], args[3]])
        return context.get_dummy_value()

    return signature, codegen


_compiled_set_vect: Any = intrinsic(_type_set_vect)


def _type_set_double(typingctx: Any, function: Any, handle: Any, value: Any) -> Any:
    """Also ``cpSpaceStep(space, dt)``, which has the same C signature."""
    signature = types.void(types.uint64, types.uint64, types.float64)

    def codegen(context: Any, builder: Any, sig: Any, args: Any) -> Any:
        callee = _function(builder, args[0], ir.VoidType(), [_POINTER, _DOUBLE])
        builder.call(callee, [builder.inttoptr(args[1], _POINTER), args[2]])
        return context.get_dummy_value()

    return signature, codegen


_compiled_set_double: Any = intrinsic(_type_set_double)


def _type_segment_query(
    typingctx: Any,
    function: Any,
    space: Any,
    ax: Any,
    ay: Any,
    bx: Any,
    by: Any,
    group: Any,
    categories_and_mask: Any,
) -> Any:
    """``cpSpaceSegmentQueryFirst(space, a, b, 0, filter, NULL)``: the first shape hit, or 0."""
    signature = types.uint64(
        types.uint64,
        types.uint64,
        types.float64,
        types.float64,
        types.float64,
        types.float64,
        types.uint64,
        types.uint64,
    )

    def codegen(context: Any, builder: Any, sig: Any, args: Any) -> Any:
        arguments = [_POINTER, _DOUBLE, _DOUBLE, _DOUBLE, _DOUBLE, _DOUBLE, _WORD, _WORD, _POINTER]
        callee = _function(builder, args[0], _POINTER, arguments)
        values = [
            builder.inttoptr(args[1], _POINTER),
            *args[2:6],
            ir.Constant(_DOUBLE, 0.0),
            args[6],
            args[7],
            ir.Constant(_POINTER, None),
        ]
        return builder.ptrtoint(builder.call(callee, values), _WORD)

    return signature, codegen


_compiled_segment_query: Any = intrinsic(_type_segment_query)


# The same calls from Python, through cffi, for platforms whose ABI the compiled declarations do
# not match: there the kernels below run as plain Python (their ``py_func``), calling these.
# Inside compiled code each resolves to its intrinsic.


def _cp_get_vect(function: Any, handle: Any) -> tuple[float, float]:
    callee = _ffi.cast("cpVect (*)(cpBody *)", int(function))
    vector = callee(_ffi.cast("cpBody *", int(handle)))
    return float(vector.x), float(vector.y)


def _cp_get_double(function: Any, handle: Any) -> float:
    callee = _ffi.cast("cpFloat (*)(cpBody *)", int(function))
    return float(callee(_ffi.cast("cpBody *", int(handle))))


def _cp_set_vect(function: Any, handle: Any, x: float, y: float) -> None:
    callee = _ffi.cast("void (*)(cpBody *, cpVect)", int(function))
    callee(_ffi.cast("cpBody *", int(handle)), (float(x), float(y)))


def _cp_set_double(function: Any, handle: Any, value: float) -> None:
    """Also ``cpSpaceStep(space, dt)``: a pointer and a double, as the setters take."""
    callee = _ffi.cast("void (*)(void *, cpFloat)", int(function))
    callee(_ffi.cast("void *", int(handle)), float(value))


def _cp_segment_query(
    function: Any,
    space: Any,
    ax: float,
    ay: float,
    bx: float,
    by: float,
    group: Any,
    categories_and_mask: Any,
) -> int:
    callee = _ffi.cast(
        "cpShape * (*)(cpSpace *, cpVect, cpVect, cpFloat, cpShapeFilter, cpSegmentQueryInfo *)",
        int(function),
    )
    word = int(categories_and_mask)
    shape_filter = (int(group), word & 0xFFFFFFFF, word >> 32)
    hit = callee(
        _ffi.cast("cpSpace *", int(space)), (ax, ay), (bx, by), 0.0, shape_filter, _ffi.NULL
    )
    return int(_ffi.cast("uintptr_t", hit))


def _lower_to(compiled: Any) -> Any:
    # Unannotated: numba compares the typing and implementation signatures, annotations too.
    def implementation(*args):  # type: ignore[no-untyped-def]
        return lambda *args: compiled(*args)

    return implementation


for _python, _compiled in (
    (_cp_get_vect, _compiled_get_vect),
    (_cp_get_double, _compiled_get_double),
    (_cp_set_vect, _compiled_set_vect),
    (_cp_set_double, _compiled_set_double),
    (_cp_segment_query, _compiled_segment_query),
):
    overload(_python)(_lower_to(_compiled))


# -- contacts ------------------------------------------------------------------------------
#
# chipmunk calls a collision handler's pre-solve for every pair of shapes touching in a substep.
# Each world's three handlers (robot-obstacle, robot-robot, robot-target) call _count_touch with
# the address of a header ``[kind, address of the world's record]``. The record (a row of
# WorldBatch's int64 ``_touch_record``) is ``[count, capacity, n robots, offset of cpArbiter.a,
# offset of cpArbiter.b, the robots' cpShape addresses..., then count entries (robot, kind,
# other cpShape)]``: the distinct pairs touched in this period, so a pair touching in several
# substeps counts once. _step_worlds adds them to ``contacts`` and empties the record.

_COUNT, _CAPACITY, _ROBOTS, _OFFSET_A, _OFFSET_B, _ROBOT_SHAPES = 0, 1, 2, 3, 4, 5
_ROBOT_ROBOT = CONTACT_KINDS.index("robot_robot")


def _type_load(typingctx: Any, address: Any) -> Any:
    def codegen(context: Any, builder: Any, sig: Any, args: Any) -> Any:
        return builder.load(builder.inttoptr(args[0], _WORD.as_pointer()))

    return types.int64(types.int64), codegen


_load: Any = intrinsic(_type_load)


def _type_store(typingctx: Any, address: Any, value: Any) -> Any:
    def codegen(context: Any, builder: Any, sig: Any, args: Any) -> Any:
        builder.store(args[1], builder.inttoptr(args[0], _WORD.as_pointer()))
        return context.get_dummy_value()

    return types.void(types.int64, types.int64), codegen


_store: Any = intrinsic(_type_store)


@njit(cache=True)
def _word(record: int, slot: int) -> int:  # pragma: no cover - compiled
    return _load(record + 8 * slot)


@njit(cache=True)
def _remember(record: int, robot: int, kind: int, other: int) -> None:  # pragma: no cover
    count = _word(record, _COUNT)
    entries = record + 8 * (_ROBOT_SHAPES + _word(record, _ROBOTS))
    for k in range(count):
        entry = entries + 24 * k
        if _load(entry) == robot and _load(entry + 8) == kind and _load(entry + 16) == other:
            return
    if count < _word(record, _CAPACITY):
        entry = entries + 24 * count
        _store(entry, robot)
        _store(entry + 8, kind)
        _store(entry + 16, other)
        _store(record, count + 1)


@njit(cache=True)
def _robot_of(record: int, shape: int) -> int:  # pragma: no cover - compiled
    for i in range(_word(record, _ROBOTS)):
        if _word(record, _ROBOT_SHAPES + i) == shape:
            return i
    return -1


@cfunc(types.void(types.int64, types.int64, types.int64), cache=True)
def _count_touch(arbiter: int, space: int, header: int) -> None:  # pragma: no cover - compiled
    """A collision handler's pre-solve: remember the touching pair in the world's record."""
    kind = _load(header)
    record = _load(header + 8)
    a = _load(arbiter + _word(record, _OFFSET_A))
    b = _load(arbiter + _word(record, _OFFSET_B))
    robot_a, robot_b = _robot_of(record, a), _robot_of(record, b)
    if robot_a >= 0:
        _remember(record, robot_a, kind, b)
    if robot_b >= 0 and (robot_a < 0 or kind == _ROBOT_ROBOT):
        _remember(record, robot_b, kind, a)


_TARGET_FREE, _TARGET_CONSTANT_VELOCITY, _TARGET_WAYPOINTS, _TARGET_RANDOM_WALK = 0, 1, 2, 3
_TARGET_KIND_CODES = {
    "static": _TARGET_FREE,
    "kicked": _TARGET_FREE,
    "constant_velocity": _TARGET_CONSTANT_VELOCITY,
    "waypoints": _TARGET_WAYPOINTS,
    "random_walk": _TARGET_RANDOM_WALK,
}


class WorldBatch:
    """``num_envs`` worlds of one scenario, every space stepped in one compiled call.

    The one stepping of the project's physics: the single env is a batch of one. Each world is
    a :class:`World` (its pymunk space, built as every reset builds it); :meth:`install` puts
    it in a slot, and :meth:`step` then drives every active world's robots, ball and moving
    obstacles through their substeps and reads their state back, in one numba loop that calls
    chipmunk by address (:class:`Chipmunk`). Contacts are counted by a compiled pre-solve
    callback, which chipmunk calls from inside that loop, into a record per world (see
    "contacts" above). The batch owns the state arrays; a :class:`World` reads its slot of
    them.
    """

    def __init__(self, scenario: Scenario, config: EnvConfig, num_envs: int) -> None:
        self.scenario = scenario
        self.config = config
        self.num_envs = num_envs
        e, n = num_envs, scenario.n_robots
        movers = scenario.moving_obstacles
        self.n_robots = n
        self.worlds: list[World | None] = [None] * e
        self._functions = Chipmunk.function_table()
        self._space = np.zeros(e, dtype=np.uint64)
        self._robot = np.zeros((e, n), dtype=np.uint64)
        self._control = np.zeros((e, n), dtype=np.uint64)
        self._target = np.zeros(e, dtype=np.uint64)
        self._target_control = np.zeros(e, dtype=np.uint64)
        self._mover = np.zeros((e, len(movers)), dtype=np.uint64)
        self._filter = np.zeros((e, n, 2), dtype=np.uint64)
        self._touch_header = np.zeros((e, len(CONTACT_KINDS), 2), dtype=np.int64)
        self._touch_header[:, :, 0] = np.arange(len(CONTACT_KINDS))
        self._touch_record = np.zeros((e, _ROBOT_SHAPES + n), dtype=np.int64)
        self._point_headers()
        self._touch_handlers: list[list[Any]] = [[] for _ in range(e)]
        self.robot_pose = np.zeros((e, n, 3))
        self.robot_velocity = np.zeros((e, n, 3))
        self.target_xy = np.zeros((e, 2))
        self.target_velocity = np.zeros((e, 2))
        self.command = np.zeros((e, n, 3))
        self.lagged_command = np.zeros((e, n, 3))
        self.contacts = np.zeros((e, n, 3), dtype=np.int64)
        self.visible = np.zeros((e, n), dtype=bool)
        self.step_count = np.zeros(e, dtype=np.int64)
        self.time_s = np.zeros(e)
        self.capsules = np.zeros((e, 0, 5))
        self.capsule_velocity = np.zeros((e, 0, 2))
        self._desired_target_velocity = np.zeros((e, 2))
        self._waypoint_index = np.zeros(e, dtype=np.int64)
        self._mover_next = np.zeros((e, len(movers)), dtype=np.int64)
        self._mover_direction = np.ones((e, len(movers)), dtype=np.int64)
        self._raw_command = np.zeros((e, n, 3))
        self._one = np.zeros(e, dtype=bool)
        longest = max((len(m.path) for m in movers), default=1)
        self._mover_path = np.zeros((len(movers), longest, 2))
        for m, spec in enumerate(movers):
            self._mover_path[m, : len(spec.path)] = spec.path
        self._mover_path_length = np.array([len(m.path) for m in movers], dtype=np.int64)
        self._mover_first_goal = np.minimum(self._mover_path_length - 1, 1)
        self._mover_speed = np.array([m.speed_mps for m in movers], dtype=np.float64)
        self._mover_loops = np.array([m.mode == "loop" for m in movers], dtype=np.bool_)
        self._mover_radius = np.array([m.radius_m for m in movers], dtype=np.float64)
        motion = scenario.target_motion
        self._target_kind = _TARGET_KIND_CODES[motion.kind]
        self._target_start_velocity = np.asarray(motion.velocity_mps, dtype=np.float64)
        self._waypoints = np.asarray(motion.waypoints, dtype=np.float64).reshape(-1, 2)
        physics = config.physics
        # A scripted ball turns back short of the boundary walls, or of its own box.
        half_field = np.array([scenario.field_width_m / 2, scenario.field_height_m / 2])
        limit = (
            half_field
            - BOUNDARY_THICKNESS_M / 2
            - scenario.target_radius_m
            - physics.target_bounce_margin_m
        )
        if motion.bounce_half_extent_m is not None:
            limit = np.minimum(limit, motion.bounce_half_extent_m)
        self._bounce_limit = limit
        model = config.robot.model
        substep_s = config.control_period_s / config.physics_substeps
        self._constants = np.array(
            [
                substep_s,
                1.0 - math.exp(-substep_s / model.lag_tau_s),
                config.target.rolling_deceleration_mps2 * substep_s,
                motion.speed_mps,
                motion.max_speed_mps,
                config.control_period_s,
                physics.spin_retention_per_substep(substep_s),
            ]
        )
        self._model = model
        self._step_worlds: Any
        self._line_of_sight: Any
        self._read_worlds: Any
        if compiled_chipmunk_supported():
            self._step_worlds, self._line_of_sight = _step_worlds, _line_of_sight
            self._read_worlds = _read_worlds
            _probe()
        else:
            self._step_worlds = _step_worlds.py_func
            self._line_of_sight = _line_of_sight.py_func
            self._read_worlds = _read_worlds.py_func

    def install(self, index: int, world: World) -> None:
        """Make ``world`` (freshly built, not stepped) the world in slot ``index``."""
        handles = world.handles()
        previous = self.worlds[index]
        if previous is not None:
            previous._batch = None
            Chipmunk.stop_counting(self._touch_handlers[index])
        self.worlds[index] = world
        world._batch, world._slot = self, index
        self._space[index] = handles.space
        self._robot[index] = handles.robots
        self._control[index] = handles.controls
        self._target[index] = handles.target
        self._target_control[index] = handles.target_control
        self._mover[index] = handles.movers
        self._filter[index] = handles.filters
        n_static = len(world.static_capsules)
        n_capsules = n_static + len(handles.movers)
        if self.capsules.shape[1] != n_capsules:
            if any(w is not None for i, w in enumerate(self.worlds) if i != index):
                raise ValueError(
                    f"world {index} has {n_capsules} obstacle capsules, the batch "
                    f"{self.capsules.shape[1]}: every world of a batch needs as many"
                )
            self.capsules = np.zeros((self.num_envs, n_capsules, 5))
            self.capsule_velocity = np.zeros((self.num_envs, n_capsules, 2))
        self.capsules[index, :n_static] = world.static_capsules
        self.capsule_velocity[index] = 0.0
        self.command[index] = 0.0
        self.lagged_command[index] = 0.0
        self.contacts[index] = 0
        self.step_count[index] = 0
        self.time_s[index] = 0.0
        self._desired_target_velocity[index] = self._target_start_velocity
        self._waypoint_index[index] = 0
        self._mover_next[index] = self._mover_first_goal
        self._mover_direction[index] = 1
        self._start_counting(index, world, handles)
        only = self._one
        only[index] = True
        self._read(only)
        only[index] = False

    def _point_headers(self) -> None:
        record = self._touch_record
        rows = record.ctypes.data + record.strides[0] * np.arange(self.num_envs)
        self._touch_header[:, :, 1] = rows[:, None]

    def _start_counting(self, index: int, world: World, handles: WorldHandles) -> None:
        """Give slot ``index`` an empty contact record sized for ``world`` and route its
        collision handlers to it."""
        # Each robot touches each other shape at most once per kind, and the kind follows from
        # the other shape's collision type: this many entries can never overflow.
        capacity = self.n_robots * len(world.space.shapes)
        width = _ROBOT_SHAPES + self.n_robots + 3 * capacity
        if self._touch_record.shape[1] < width:
            grown = np.zeros((self.num_envs, width), dtype=np.int64)
            grown[:, : self._touch_record.shape[1]] = self._touch_record
            grown[:, _CAPACITY] = (width - _ROBOT_SHAPES - self.n_robots) // 3
            self._touch_record = grown
            self._point_headers()
        record = self._touch_record[index]
        record[_COUNT] = 0
        record[_CAPACITY] = (self._touch_record.shape[1] - _ROBOT_SHAPES - self.n_robots) // 3
        record[_ROBOTS] = self.n_robots
        record[_OFFSET_A], record[_OFFSET_B] = Chipmunk.arbiter_shape_offsets()
        record[_ROBOT_SHAPES : _ROBOT_SHAPES + self.n_robots] = handles.robot_shapes
        headers = self._touch_header[index]
        addresses = headers.ctypes.data + headers.strides[0] * np.arange(len(CONTACT_KINDS))
        self._touch_handlers[index] = Chipmunk.count_contacts(world.space, addresses.tolist())

    def step(
        self,
        actions: NDArray[np.float64],
        alive: NDArray[np.bool_],
        walk_noise: NDArray[np.float64],
        active: NDArray[np.bool_],
    ) -> None:
        """Advance every active world one control period, then :meth:`see`.

        Args:
            actions: ``(E, N, 3)`` normalised actions, clipped to [-1, 1].
            alive: ``(E, N)`` robots not done (the others get a zero command).
            walk_noise: ``(E, 2)`` the random walk's velocity draw of this period (m/s),
                ignored for other target motions.
            active: ``(E,)`` worlds to step.
        """
        model = self._model
        self._step_worlds(
            self._functions,
            self._space,
            self._robot,
            self._control,
            self._target,
            self._target_control,
            self._mover,
            actions,
            alive,
            walk_noise,
            active,
            model.lower,
            model.upper,
            model.wheel_jacobian,
            model.max_wheel_speed_mps,
            self.config.physics_substeps,
            self._constants,
            self._target_kind,
            self._waypoints,
            self._bounce_limit,
            self._mover_path,
            self._mover_path_length,
            self._mover_speed,
            self._mover_loops,
            self._raw_command,
            self.command,
            self.lagged_command,
            self._desired_target_velocity,
            self._waypoint_index,
            self._mover_next,
            self._mover_direction,
            self.target_xy,
            self.step_count,
            self.time_s,
            self.contacts,
            self._touch_record,
        )
        self._read(active)
        self.see(alive, active)

    def _read(self, active: NDArray[np.bool_]) -> None:
        """The state of the active worlds' robots, ball and moving obstacles, from chipmunk."""
        self._read_worlds(
            self._functions,
            self._robot,
            self._target,
            self._mover,
            self._mover_radius,
            active,
            self.robot_pose,
            self.robot_velocity,
            self.target_xy,
            self.target_velocity,
            self.capsules,
            self.capsule_velocity,
        )

    def see(self, alive: NDArray[np.bool_], active: NDArray[np.bool_]) -> None:
        """:attr:`visible` of the active worlds: which robots that are alive and within camera
        range (the distance measured as the camera measures it) see the ball's centre from
        their own, past every obstacle (and every other robot, with
        ``SensorConfig.robots_occlude``)."""
        self._line_of_sight(
            self._functions,
            self._space,
            self._filter,
            self.robot_pose,
            self.target_xy,
            alive,
            active,
            self.config.sensor.range_m,
            self.visible,
        )


_PROBED: list[bool] = []


def _probe() -> None:
    """Check the compiled calls against pymunk's on a throwaway body and space, once."""
    if _PROBED:
        return
    space = pymunk.Space()
    body = pymunk.Body(1.0, 1.0)
    body.position = (0.25, -1.5)
    body.velocity = (0.125, 2.0)
    body.angle = 0.75
    shape = pymunk.Circle(body, 0.5)
    space.add(body, shape)
    words = np.array(Chipmunk.filter_words(pymunk.ShapeFilter()), dtype=np.uint64)
    got = _probe_calls(
        Chipmunk.function_table(), Chipmunk.address(space), Chipmunk.address(body), words
    )
    expected = (0.25, -1.5, 0.125, 2.0, 0.75, Chipmunk.shape_address(shape))
    if got != expected:
        raise RuntimeError(
            f"compiled chipmunk calls disagree with pymunk on this platform: {got} against "
            f"{expected}"
        )
    _PROBED.append(True)


@njit(cache=True)
def _probe_calls(
    functions: NDArray[np.uint64], space: int, body: int, words: NDArray[np.uint64]
) -> tuple[float, float, float, float, float, int]:  # pragma: no cover - compiled
    x, y = _cp_get_vect(functions[_GET_POSITION], np.uint64(body))
    vx, vy = _cp_get_vect(functions[_GET_VELOCITY], np.uint64(body))
    angle = _cp_get_double(functions[_GET_ANGLE], np.uint64(body))
    hit = _cp_segment_query(
        functions[_SEGMENT_QUERY_FIRST],
        np.uint64(space),
        -3.0,
        -1.5,
        3.0,
        -1.5,
        words[0],
        words[1],
    )
    return x, y, vx, vy, angle, int(hit)


@njit(cache=True)
def _step_worlds(
    functions: NDArray[np.uint64],
    space: NDArray[np.uint64],
    robot: NDArray[np.uint64],
    control: NDArray[np.uint64],
    target: NDArray[np.uint64],
    target_control: NDArray[np.uint64],
    mover: NDArray[np.uint64],
    actions: NDArray[np.float64],
    alive: NDArray[np.bool_],
    walk_noise: NDArray[np.float64],
    active: NDArray[np.bool_],
    lower: NDArray[np.float64],
    upper: NDArray[np.float64],
    wheel_jacobian: NDArray[np.float64],
    max_wheel_speed_mps: float,
    substeps: int,
    constants: NDArray[np.float64],
    target_kind: int,
    waypoints: NDArray[np.float64],
    bounce_limit: NDArray[np.float64],
    mover_path: NDArray[np.float64],
    mover_path_length: NDArray[np.int64],
    mover_speed: NDArray[np.float64],
    mover_loops: NDArray[np.bool_],
    raw_command: NDArray[np.float64],
    command: NDArray[np.float64],
    lagged: NDArray[np.float64],
    desired: NDArray[np.float64],
    waypoint_index: NDArray[np.int64],
    mover_next: NDArray[np.int64],
    mover_direction: NDArray[np.int64],
    target_xy: NDArray[np.float64],
    step_count: NDArray[np.int64],
    time_s: NDArray[np.float64],
    contacts: NDArray[np.int64],
    touch_record: NDArray[np.int64],
) -> None:  # pragma: no cover - compiled
    """:meth:`WorldBatch.step`: per active world, the command, the scripted ball's plan of
    this period, then every substep's drives and ``cpSpaceStep``, then the period's contacts
    taken from the world's ``touch_record`` (filled by :func:`_count_touch`).

    ``constants`` is ``[substep (s), lag factor per substep, rolling slowdown per substep
    (m/s), scripted ball speed (m/s), random walk's top speed (m/s), control period (s),
    spin retention per substep]``.
    """
    substep_s, alpha, rolling_slowdown = constants[0], constants[1], constants[2]
    target_speed, target_max_speed, period_s = constants[3], constants[4], constants[5]
    spin_retention = constants[6]
    get_position, get_velocity = functions[_GET_POSITION], functions[_GET_VELOCITY]
    get_angle, get_angular_velocity = functions[_GET_ANGLE], functions[_GET_ANGULAR_VELOCITY]
    set_velocity, set_angular_velocity = functions[_SET_VELOCITY], functions[_SET_ANGULAR_VELOCITY]
    space_step = functions[_SPACE_STEP]
    n_robots, n_movers = robot.shape[1], mover.shape[1]
    for e in range(space.shape[0]):
        if not active[e]:
            continue
        step_count[e] += 1
        time_s[e] = step_count[e] * period_s
        contacts[e] = 0
        _action_rows_to_command(
            actions[e], alive[e], raw_command[e], lower, upper, wheel_jacobian, max_wheel_speed_mps
        )
        _saturate_rows(
            raw_command[e], command[e], lower, upper, wheel_jacobian, max_wheel_speed_mps
        )
        # The scripted ball's desired velocity, once per control period.
        if target_kind == _TARGET_WAYPOINTS:
            k = waypoint_index[e]
            dx = waypoints[k, 0] - target_xy[e, 0]
            dy = waypoints[k, 1] - target_xy[e, 1]
            distance = math.hypot(dx, dy)
            if distance <= target_speed * period_s + 1e-9:
                k = (k + 1) % waypoints.shape[0]
                waypoint_index[e] = k
                dx = waypoints[k, 0] - target_xy[e, 0]
                dy = waypoints[k, 1] - target_xy[e, 1]
                distance = math.hypot(dx, dy)
            if distance > 1e-9:
                desired[e, 0] = target_speed * dx / distance
                desired[e, 1] = target_speed * dy / distance
            else:
                desired[e, 0] = 0.0
                desired[e, 1] = 0.0
        elif target_kind == _TARGET_RANDOM_WALK:
            vx = desired[e, 0] + walk_noise[e, 0]
            vy = desired[e, 1] + walk_noise[e, 1]
            speed = math.hypot(vx, vy)
            if speed > target_max_speed:
                scale = target_max_speed / speed
                vx *= scale
                vy *= scale
            desired[e, 0] = vx
            desired[e, 1] = vy
        if target_kind == _TARGET_CONSTANT_VELOCITY or target_kind == _TARGET_RANDOM_WALK:
            for axis in range(2):
                position, velocity = target_xy[e, axis], desired[e, axis]
                if abs(position) >= bounce_limit[axis] and np.sign(position) == np.sign(velocity):
                    desired[e, axis] = -velocity
        for _ in range(substeps):
            for i in range(n_robots):
                # The first-order lag of the wheel controllers, one entry at a time.
                v = lagged[e, i, 0]
                vn = lagged[e, i, 1]
                w = lagged[e, i, 2]
                v += alpha * (command[e, i, 0] - v)
                vn += alpha * (command[e, i, 1] - vn)
                w += alpha * (command[e, i, 2] - w)
                lagged[e, i, 0] = v
                lagged[e, i, 1] = vn
                lagged[e, i, 2] = w
                angle = _cp_get_double(get_angle, robot[e, i])
                c, s = math.cos(angle), math.sin(angle)
                _cp_set_vect(set_velocity, control[e, i], c * v - s * vn, s * v + c * vn)
                _cp_set_double(set_angular_velocity, control[e, i], w)
            if target_control[e] != 0:
                _cp_set_vect(set_velocity, target_control[e], desired[e, 0], desired[e, 1])
            else:
                # Floor friction on a free ball, as pymunk's velocity * (slowed / speed).
                x, y = _cp_get_vect(get_velocity, target[e])
                speed = math.sqrt(x**2 + y**2)
                if speed > 0.0:
                    scale = max(0.0, speed - rolling_slowdown) / speed
                    _cp_set_vect(set_velocity, target[e], x * scale, y * scale)
                spin = _cp_get_double(get_angular_velocity, target[e])
                if spin != 0.0:
                    _cp_set_double(set_angular_velocity, target[e], spin_retention * spin)
            for m in range(n_movers):
                # A moving obstacle heads for the next point of its path.
                px, py = _cp_get_vect(get_position, mover[e, m])
                k = mover_next[e, m]
                dx, dy = mover_path[m, k, 0] - px, mover_path[m, k, 1] - py
                distance = math.hypot(dx, dy)
                length = mover_path_length[m]
                if distance <= mover_speed[m] * substep_s + 1e-9 and length > 1:
                    if mover_loops[m]:
                        k = (k + 1) % length
                    else:
                        if not 0 <= k + mover_direction[e, m] < length:
                            mover_direction[e, m] = -mover_direction[e, m]
                        k += mover_direction[e, m]
                    mover_next[e, m] = k
                    dx, dy = mover_path[m, k, 0] - px, mover_path[m, k, 1] - py
                    distance = math.hypot(dx, dy)
                if distance > 1e-9:
                    vx, vy = mover_speed[m] * dx / distance, mover_speed[m] * dy / distance
                else:
                    vx, vy = 0.0, 0.0
                _cp_set_vect(set_velocity, mover[e, m], vx, vy)
            _cp_set_double(space_step, space[e], substep_s)
        record = touch_record[e]
        entries = _ROBOT_SHAPES + record[_ROBOTS]
        for k in range(record[_COUNT]):
            contacts[e, record[entries + 3 * k], record[entries + 3 * k + 1]] += 1
        record[_COUNT] = 0


@njit(cache=True)
def _read_worlds(
    functions: NDArray[np.uint64],
    robot: NDArray[np.uint64],
    target: NDArray[np.uint64],
    mover: NDArray[np.uint64],
    mover_radius: NDArray[np.float64],
    active: NDArray[np.bool_],
    robot_pose: NDArray[np.float64],
    robot_velocity: NDArray[np.float64],
    target_xy: NDArray[np.float64],
    target_velocity: NDArray[np.float64],
    capsules: NDArray[np.float64],
    capsule_velocity: NDArray[np.float64],
) -> None:  # pragma: no cover - compiled
    """The robots, ball and moving obstacles of every active world, read from chipmunk."""
    get_position, get_velocity = functions[_GET_POSITION], functions[_GET_VELOCITY]
    get_angle, get_angular_velocity = functions[_GET_ANGLE], functions[_GET_ANGULAR_VELOCITY]
    n_robots, n_movers = robot.shape[1], mover.shape[1]
    first_mover = capsules.shape[1] - n_movers
    for e in range(robot.shape[0]):
        if not active[e]:
            continue
        for i in range(n_robots):
            x, y = _cp_get_vect(get_position, robot[e, i])
            vx, vy = _cp_get_vect(get_velocity, robot[e, i])
            robot_pose[e, i, 0], robot_pose[e, i, 1] = x, y
            robot_pose[e, i, 2] = _cp_get_double(get_angle, robot[e, i])
            robot_velocity[e, i, 0], robot_velocity[e, i, 1] = vx, vy
            robot_velocity[e, i, 2] = _cp_get_double(get_angular_velocity, robot[e, i])
        tx, ty = _cp_get_vect(get_position, target[e])
        target_xy[e, 0], target_xy[e, 1] = tx, ty
        target_velocity[e, 0], target_velocity[e, 1] = _cp_get_vect(get_velocity, target[e])
        for m in range(n_movers):
            x, y = _cp_get_vect(get_position, mover[e, m])
            row = capsules[e, first_mover + m]
            row[0], row[1], row[2], row[3], row[4] = x, y, x, y, mover_radius[m]
            vx, vy = _cp_get_vect(get_velocity, mover[e, m])
            capsule_velocity[e, first_mover + m, 0] = vx
            capsule_velocity[e, first_mover + m, 1] = vy


@njit(cache=True)
def _line_of_sight(
    functions: NDArray[np.uint64],
    space: NDArray[np.uint64],
    query_filter: NDArray[np.uint64],
    robot_pose: NDArray[np.float64],
    target_xy: NDArray[np.float64],
    alive: NDArray[np.bool_],
    active: NDArray[np.bool_],
    range_m: float,
    visible: NDArray[np.bool_],
) -> None:  # pragma: no cover - compiled
    segment_query = functions[_SEGMENT_QUERY_FIRST]
    for e in range(space.shape[0]):
        if not active[e]:
            continue
        tx, ty = target_xy[e, 0], target_xy[e, 1]
        for i in range(robot_pose.shape[1]):
            dx, dy = tx - robot_pose[e, i, 0], ty - robot_pose[e, i, 1]
            seen = False
            if alive[e, i] and math.sqrt(dx * dx + dy * dy) <= range_m:
                seen = (
                    _cp_segment_query(
                        segment_query,
                        space[e],
                        robot_pose[e, i, 0],
                        robot_pose[e, i, 1],
                        tx,
                        ty,
                        query_filter[e, i, 0],
                        query_filter[e, i, 1],
                    )
                    == 0
                )
            visible[e, i] = seen
