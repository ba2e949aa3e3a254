"""The chipmunk adapter against pymunk's public API, and its struct layout against the C one.

``envs.physics.Chipmunk`` is the one place that reaches under pymunk (by address, from compiled
code). These tests play whole episodes through it and through a stepper written only with
pymunk's public ``Body`` and ``Space`` API (``Space.step``, ``Body.velocity``, ...), and require
the same trajectories, contacts and lines of sight, bit for bit.
"""

from __future__ import annotations

import dataclasses
import math
import struct

import numpy as np
import pymunk
import pytest
from gymnasium.utils import seeding
from pymunk._chipmunk import ffi

import envs.physics
from envs import EnvConfig, PhysicsConfig, TargetMotion, get_scenario
from envs.env import TargetTrackingEnv, draw_start
from envs.info_keys import CONTACT_KINDS
from envs.physics import Chipmunk, World
from envs.scenario import BOUNDARY_THICKNESS_M, Scenario
from envs.vector import BatchedTargetTracking


class PublicStepper:
    """One world stepped with pymunk's public API only: the reference for the compiled loop."""

    def __init__(self, world: World, scenario: Scenario, config: EnvConfig) -> None:
        self.world, self.scenario, self.config = world, scenario, config
        n = len(world.robot_bodies)
        self.lagged = np.zeros((n, 3))
        motion = scenario.target_motion
        self.desired = np.asarray(motion.velocity_mps, dtype=np.float64)
        self.waypoint = 0
        self.mover_next = [1 if len(m.spec.path) > 1 else 0 for m in world._movers]
        self.mover_direction = [1 for _ in world._movers]
        self.substep_s = config.control_period_s / config.physics_substeps
        half = np.array([scenario.field_width_m / 2, scenario.field_height_m / 2])
        self.limit = (
            half
            - BOUNDARY_THICKNESS_M / 2
            - scenario.target_radius_m
            - config.physics.target_bounce_margin_m
        )
        self.contacts = np.zeros((n, 3), dtype=np.int64)
        # Contacts through pymunk's Python callbacks: each pair touched in a period counts once.
        self.robot_index = {shape: i for i, shape in enumerate(world.robot_shapes)}
        self.touching: set[tuple[int, int, int]] = set()
        for kind, name in enumerate(CONTACT_KINDS):
            world.space.on_collision(
                *envs.physics._CONTACT_PAIRS[name], pre_solve=self._on_touch, data=kind
            )

    def _on_touch(self, arbiter: pymunk.Arbiter, space: pymunk.Space, kind: int) -> None:
        a, b = arbiter.shapes
        self.touching.add((self.robot_index[a], kind, id(b)))
        if kind == CONTACT_KINDS.index("robot_robot"):
            self.touching.add((self.robot_index[b], kind, id(a)))

    def step(self, action: np.ndarray) -> None:
        model, world, motion = self.config.robot.model, self.world, self.scenario.target_motion
        alive = np.ones(len(action), dtype=bool)
        command = model.saturate_rows(model.action_rows_to_command(action, alive))
        position = np.array(world.target_body.position)
        if motion.kind == "waypoints":
            goal = np.asarray(motion.waypoints[self.waypoint])
            delta = goal - position
            distance = float(np.hypot(*delta))
            if distance <= motion.speed_mps * self.config.control_period_s + 1e-9:
                self.waypoint = (self.waypoint + 1) % len(motion.waypoints)
                delta = np.asarray(motion.waypoints[self.waypoint]) - position
                distance = float(np.hypot(*delta))
            self.desired = motion.speed_mps * delta / distance if distance > 1e-9 else np.zeros(2)
        if motion.kind == "constant_velocity":
            outward = (np.abs(position) >= self.limit) & (
                np.sign(position) == np.sign(self.desired)
            )
            self.desired = np.where(outward, -self.desired, self.desired)
        alpha = 1.0 - math.exp(-self.substep_s / model.lag_tau_s)
        slowdown = self.config.target.rolling_deceleration_mps2 * self.substep_s
        spin_retention = self.config.physics.spin_retention_per_substep(self.substep_s)
        for _ in range(self.config.physics_substeps):
            for i, (body, control) in enumerate(
                zip(world.robot_bodies, world.control_bodies, strict=True)
            ):
                for k in range(3):
                    self.lagged[i, k] += alpha * (command[i, k] - self.lagged[i, k])
                v, vn, w = self.lagged[i].tolist()
                c, s = math.cos(body.angle), math.sin(body.angle)
                control.velocity = (c * v - s * vn, s * v + c * vn)
                control.angular_velocity = w
            ball = world.target_body
            if world.target_control is not None:
                world.target_control.velocity = (float(self.desired[0]), float(self.desired[1]))
            else:
                x, y = ball.velocity
                speed = math.sqrt(x**2 + y**2)
                if speed > 0.0:
                    scale = max(0.0, speed - slowdown) / speed
                    ball.velocity = (x * scale, y * scale)
                if ball.angular_velocity != 0.0:
                    ball.angular_velocity = spin_retention * ball.angular_velocity
            for m, mover in enumerate(world._movers):
                self._drive(m, mover)
            world.space.step(self.substep_s)
        self.contacts[:] = 0
        for i, kind, _ in self.touching:
            self.contacts[i, kind] += 1
        self.touching.clear()

    def _drive(self, m: int, mover) -> None:
        spec, path = mover.spec, mover.spec.path
        position = np.array(mover.body.position)
        delta = np.asarray(path[self.mover_next[m]]) - position
        distance = float(np.hypot(*delta))
        if distance <= spec.speed_mps * self.substep_s + 1e-9 and len(path) > 1:
            if spec.mode == "loop":
                self.mover_next[m] = (self.mover_next[m] + 1) % len(path)
            else:
                if not 0 <= self.mover_next[m] + self.mover_direction[m] < len(path):
                    self.mover_direction[m] = -self.mover_direction[m]
                self.mover_next[m] += self.mover_direction[m]
            delta = np.asarray(path[self.mover_next[m]]) - position
            distance = float(np.hypot(*delta))
        velocity = spec.speed_mps * delta / distance if distance > 1e-9 else np.zeros(2)
        mover.body.velocity = (float(velocity[0]), float(velocity[1]))

    def robot_pose(self) -> np.ndarray:
        return np.array([(*b.position, b.angle) for b in self.world.robot_bodies])

    def visible(self) -> np.ndarray:
        target = self.world.target_body.position
        seen = []
        for body, shape_filter in zip(
            self.world.robot_bodies, self.world._query_filters, strict=True
        ):
            in_range = (target - body.position).length <= self.config.sensor.range_m
            hit = self.world.space.segment_query_first(body.position, target, 0.0, shape_filter)
            seen.append(in_range and hit is None)
        return np.array(seen)


def _constant_velocity_ball() -> Scenario:
    motion = TargetMotion(kind="constant_velocity", velocity_mps=(0.9, -0.6))
    return dataclasses.replace(
        get_scenario("open_field"), name="open_field_drifting_ball", target_motion=motion
    )


EPISODES = [
    ("paper_wall", 0),
    ("cluttered", 1),
    ("moving_obstacles", 2),
    ("moving_target", 3),
    ("open_field", 4),
    ("team_of_n", 5),
]


@pytest.mark.parametrize(("name", "seed"), [*EPISODES, ("constant_velocity", 6)])
def test_the_adapter_plays_whole_episodes_as_pymunks_public_api(name: str, seed: int) -> None:
    scenario = _constant_velocity_ball() if name == "constant_velocity" else get_scenario(name)
    scenario = dataclasses.replace(scenario, time_limit_s=8.0)
    env = TargetTrackingEnv(scenario)
    env.reset(seed=seed)
    rng = seeding.np_random(seed)[0]
    robot_xy, robot_theta, discs = draw_start(env.scenario, rng)
    reference = PublicStepper(
        World(env.scenario, env.config, robot_xy, robot_theta, discs, rng), env.scenario, env.config
    )
    actions = np.random.default_rng(seed)
    touched = 0
    for step in range(env.max_steps):
        # Flat out towards the middle every other second, for contacts with walls, mates, ball.
        if (step // 25) % 2:
            action = np.tile([1.0, 0.0, 0.3], (env.n_robots, 1))
        else:
            action = actions.uniform(-1.0, 1.0, (env.n_robots, 3))
        env.step(dict(zip(env.agents, action, strict=True)))
        reference.step(action)
        world = env.world
        assert world is not None
        assert np.array_equal(world.robot_pose, reference.robot_pose()), step
        assert np.array_equal(
            world.robot_velocity,
            [(*b.velocity, b.angular_velocity) for b in reference.world.robot_bodies],
        )
        assert np.array_equal(world.target_xy, reference.world.target_body.position)
        assert np.array_equal(world.target_velocity, reference.world.target_body.velocity)
        movers = [(*m.body.position, *m.body.position) for m in reference.world._movers]
        if movers:
            assert np.array_equal(world.capsules[-len(movers) :, :4], movers)
        assert np.array_equal(world.contacts, reference.contacts), step
        assert np.array_equal(env.visible, reference.visible()), step
        touched += int(reference.contacts.sum())
    if name in ("cluttered", "paper_wall", "team_of_n"):
        assert touched > 0, "the episode was meant to hold contacts"


def test_shape_filter_words_match_the_c_struct() -> None:
    # pymunk's NamedTuple and chipmunk's cdef name the same fields in the same order.
    fields = [name for name, _ in ffi.typeof("cpShapeFilter").fields]
    assert fields == list(pymunk.ShapeFilter._fields) == ["group", "categories", "mask"]
    assert ffi.sizeof("cpShapeFilter") == 16
    assert ffi.offsetof("cpShapeFilter", "group") == 0
    assert ffi.offsetof("cpShapeFilter", "categories") == 8
    assert ffi.offsetof("cpShapeFilter", "mask") == 12
    for shape_filter in (
        pymunk.ShapeFilter(),
        pymunk.ShapeFilter(group=3, categories=0b010, mask=0b101),
        pymunk.ShapeFilter(group=2**40 + 7, categories=0xFFFFFFFF, mask=0x80000001),
    ):
        struct_bytes = bytes(ffi.buffer(ffi.new("cpShapeFilter *", tuple(shape_filter))))
        assert struct_bytes == struct.pack("<QQ", *Chipmunk.filter_words(shape_filter))


def test_the_python_fallback_plays_as_the_compiled_loop(monkeypatch) -> None:
    """Where the compiled declarations do not match the C ABI the same kernels run as Python,
    calling chipmunk through cffi: the trajectories must not change."""

    def play(scenario: str) -> tuple[np.ndarray, np.ndarray]:
        batched = BatchedTargetTracking(scenario, 2)
        single = TargetTrackingEnv(scenario)
        batched.reset(seed=7)
        single.reset(seed=7)
        rng = np.random.default_rng(7)
        observations, singles = [], []
        for _ in range(30):
            action = rng.uniform(-1.0, 1.0, (2, batched.n_robots, 3))
            observations.append(batched.step(action)[0])
            singles.append(single.step(dict(zip(single.agents, action[0], strict=True)))[0])
        return np.array(observations), np.array([list(o.values()) for o in singles])

    compiled = {name: play(name) for name in ("cluttered", "moving_obstacles")}
    monkeypatch.setattr(envs.physics, "compiled_chipmunk_supported", lambda: False)
    for name, (batched, single) in compiled.items():
        fallback_batched, fallback_single = play(name)
        assert np.array_equal(batched, fallback_batched)
        assert np.array_equal(single, fallback_single)


def test_spin_retention_per_second_does_not_depend_on_the_substeps() -> None:
    per_second = PhysicsConfig(target_spin_retention_per_s=0.1)
    assert per_second.spin_retention_per_substep(0.01) ** 4 == pytest.approx(
        per_second.spin_retention_per_substep(0.04)
    )
    assert per_second.spin_retention_per_substep(0.04) ** 25 == pytest.approx(0.1)
    assert PhysicsConfig().spin_retention_per_substep(0.01) == 0.9
    with pytest.raises(ValueError, match="target_spin_retention_per_s"):
        PhysicsConfig(target_spin_retention_per_s=0.0)
    with pytest.raises(ValueError, match="obstacle_elasticity"):
        PhysicsConfig(obstacle_elasticity=1.5)
