"""The NMPFC's predictor: what one robot expects itself, its mates and the target to do.

Everything is decoded from the robot's own observation through :class:`ObservationLayout`. The
predictor works in the observation's frame: positions relative to the robot's current position,
world axes. Over the prediction horizon (steps ``1..Np`` of ``control_period_s``):

- the robot follows its omni model, :func:`envs.kinematics.integrate` (saturation, lag, substeps),
  from its current heading and lagged body velocity;
- each mate moves at its last known velocity, starting from its RTDB entry extrapolated over the
  entry's age; a mate slower than ``mate_speed_gate_mps`` holds still (``NMPFCConfig``);
- the target moves at its CTE velocity;
- obstacles are static during the horizon, as in the paper (section 4.2).

The distance term's path (choice, ``NMPFCConfig.distance_path``): the attraction of eq. (1) pulls
straight at the target, so a wall between robot and target is a local minimum of the cost that
no short horizon escapes (the APF trap; the paper leaves "path planner" escapes to future work).

- ``geodesic`` (the default): the predictor builds the robot's distance field to the ring
  (:mod:`controllers.planning`) once per control step from the capsules it observes (and,
  with ``obstacle_memory``, the static ones it remembers: :mod:`controllers.nmpfc.memory`), and
  the distance term reads it at every predicted position: the length of the shortest
  collision-free path to where the robot sees the target, then along the line of sight to the
  ring. Concave walls, corners and doors are handled alike; where nothing can hide the target
  it is the paper's term exactly.
- ``detour``: when the straight path to the ring at ``D_val`` around the target is blocked by an
  obstacle, the predictor picks the shorter way round that obstacle's nearer end, a *detour
  point* ``g`` kept ``detour_margin_m`` clear of it, and the distance term then measures the
  path length ``|g - x| + |target - g|`` instead of ``|target - x|`` (see
  :mod:`controllers.nmpfc.cost`). Only the nearest blocking obstacle is rounded, so the inside
  of a U or an L traps the robot; kept for the ablation.
- ``straight``: the paper's term, ``|D_val - |target - x||``.

Mate and obstacle slots are compacted (real slots first, the batch cut to the most any row needs)
so padded slots cost nothing; masked slots contribute exactly zero to every term, so compaction
does not change the cost.
"""

from __future__ import annotations

from dataclasses import dataclass, fields, replace
from typing import TYPE_CHECKING, Any, cast

import numpy as np
from numba import njit
from numpy.typing import NDArray

from controllers.nmpfc.config import DISTANCE_PATHS
from controllers.nmpfc.memory import PlannerCapsules
from controllers.planning import build_fields
from envs.geometry import CAPSULE_WIDTH, capsule_clearance
from envs.kinematics import RolloutConstants, RolloutPlan, integrate
from envs.layout import ObservationLayout
from envs.plant import Plant
from envs.scenario import field_boundary_capsules

if TYPE_CHECKING:
    from controllers.nmpfc.config import NMPFCConfig


@dataclass(frozen=True)
class Scene:
    """What the objective needs about ``B`` robots' surroundings, decoded from observations.

    Positions are relative to each robot's current position, in world axes (m).
    """

    heading: NDArray[np.float64]
    """``(B,)`` current heading theta (rad)."""
    body_velocity: NDArray[np.float64]
    """``(B, 3)`` current robot-frame velocity ``[v, vn, w]`` (m/s, m/s, rad/s)."""
    previous_command: NDArray[np.float64]
    """``(B, 3)`` the command applied last step, physical units: ``U(k - 1)`` of the CE term."""
    finite: NDArray[np.bool_]
    """``(B,)`` whether the observation was finite; non-finite rows are decoded as zeros."""
    target_known: NDArray[np.bool_]
    """``(B,)`` whether the CTE has a track of the target."""
    target_xy: NDArray[np.float64]
    """``(B, Np, 2)`` predicted target position at steps ``1..Np`` (m)."""
    target_velocity: NDArray[np.float64]
    """``(B, 2)`` CTE target velocity (m/s)."""
    mates_now: NDArray[np.float64]
    """``(B, M, 2)`` mates' estimated current positions (m)."""
    mates_xy: NDArray[np.float64]
    """``(B, Np, M, 2)`` mates' predicted positions at steps ``1..Np`` (m)."""
    mate_mask: NDArray[np.bool_]
    """``(B, M)`` which mate slots are real."""
    capsules: NDArray[np.float64]
    """``(B, K, 5)`` static obstacle capsules (m)."""
    capsule_mask: NDArray[np.bool_]
    """``(B, K)`` which obstacle slots are real."""
    blocked: NDArray[np.bool_]
    """``(B,)`` whether an obstacle blocks the straight way to the target's ring."""
    detour_xy: NDArray[np.float64]
    """``(B, 2)`` the detour point ``g`` where blocked, else the target now (m)."""
    detour_remaining_m: NDArray[np.float64]
    """``(B, Np)`` ``|target - g|`` at each step where blocked, else 0 (m)."""
    attraction_anchor: NDArray[np.float64]
    """``(B, Np, 2)`` ``g`` where blocked, else the predicted target (m)."""
    field_values: NDArray[np.float64]
    """``(B, NY, NX)`` each robot's distance field to the ring (m), see
    :class:`controllers.planning.DistanceFields`."""
    field_sees: NDArray[np.bool_]
    """``(B, NY, NX)`` the field's nodes in sight of the target."""
    field_origin: NDArray[np.float64]
    """``(B, 2)`` the field's node ``(0, 0)`` (m)."""
    field_shape: NDArray[np.int64]
    """``(B, 2)`` the field's nodes along x and y."""
    field_status: NDArray[np.int64]
    """``(B,)`` plan status code (:data:`controllers.planning.PLAN_STATUSES`); the distance term
    reads the field only where it is ``ok``."""
    path_excess_m: NDArray[np.float64]
    """``(B,)`` how much longer the robot's way to the ring is, from where it stands, than the
    straight distance term ``|D_val - d|`` (m; 0 without a field): the field's detour now.
    Measured only for :attr:`NMPFCConfig.information_gate_m`, which alone reads it (0 without)."""

    @property
    def size(self) -> int:
        return int(self.heading.shape[0])

    @property
    def target_still(self) -> NDArray[np.bool_]:
        """``(B,)`` rows whose target is taken as still (:func:`still_targets`)."""
        return still_targets(self.target_velocity)

    def rows(self, index: NDArray[np.intp]) -> Scene:
        """The scene of the given robots only (every field has the batch first)."""
        return Scene(**{f.name: getattr(self, f.name)[index] for f in fields(Scene)})

    def keep_obstacles(self, keep: NDArray[np.bool_]) -> Scene:
        """The scene with only the obstacle slots where ``keep`` ``(B, K)`` holds, compacted."""
        keep = keep & self.capsule_mask
        gather, count = _compaction(keep)
        return replace(
            self, capsules=self.capsules[gather][:, :count], capsule_mask=keep[gather][:, :count]
        )


def still_targets(target_velocity: NDArray[np.float64]) -> NDArray[np.bool_]:
    """``(B,)`` rows whose target velocity ``(B, 2)`` is zero: the controller zeroes the
    velocity of a target it takes as still (below its speed gate, or a new track)."""
    return np.all(target_velocity == 0.0, axis=1)


def _compaction(keep: NDArray[np.bool_]) -> tuple[tuple[NDArray[np.intp], NDArray[np.intp]], int]:
    """Index putting each row's kept slots first, and the most slots any row keeps."""
    order = np.argsort(~keep, axis=1, kind="stable")
    rows = np.arange(keep.shape[0])[:, None]
    return (rows, order), int(keep.sum(axis=1).max(initial=0))


def _cross(u: NDArray[np.float64], v: NDArray[np.float64]) -> NDArray[np.float64]:
    return u[..., 0] * v[..., 1] - u[..., 1] * v[..., 0]


def _point_segment_distance(
    points: NDArray[np.float64], segments: NDArray[np.float64]
) -> NDArray[np.float64]:
    """Distance from points ``(..., 2)`` to segments ``(..., 4)``, broadcast elementwise."""
    # A zero-radius capsule is its segment, and a zero-radius point is the point.
    cores = np.concatenate([segments, np.zeros((*segments.shape[:-1], 1))], axis=-1)
    return capsule_clearance(points, cores[..., None, :])[..., 0]


def _segment_gap(first: NDArray[np.float64], second: NDArray[np.float64]) -> NDArray[np.float64]:
    """Distance between segments ``(..., 4)`` given as ``(ax, ay, bx, by)``; 0 where they cross."""
    p0, p1 = first[..., 0:2], first[..., 2:4]
    q0, q1 = second[..., 0:2], second[..., 2:4]
    ends = np.minimum(
        np.minimum(_point_segment_distance(p0, second), _point_segment_distance(p1, second)),
        np.minimum(_point_segment_distance(q0, first), _point_segment_distance(q1, first)),
    )
    crossing = (_cross(p1 - p0, q0 - p0) * _cross(p1 - p0, q1 - p0) < 0) & (
        _cross(q1 - q0, p0 - q0) * _cross(q1 - q0, p1 - q0) < 0
    )
    return np.where(crossing, 0.0, ends)


class Predictor:
    """Decodes observations and predicts the robot's poses over the horizon.

    Build once per controller; :meth:`robot_poses` is the hot path and is batched over robots
    and candidate control sequences.

    Args:
        layout: the observation layout.
        plant: the robots as the world runs them: omni model, control period, physics substeps
            and radius (the detour's clearances).
        settings: the controller's settings; read are Np and Nc (steps), D_val
            (``cost.desired_distance_m``, the ring the detour leads to), ``distance_path`` (see
            the module docstring), ``detour_margin_m`` (the clearance kept when rounding an
            obstacle end, for ``detour``), ``planner`` (the distance field's grid, for
            ``geodesic``) and ``mate_speed_gate_mps`` (mates slower than this are predicted to
            hold still, m/s; 0: every mate moves at its last known velocity).
    """

    def __init__(self, layout: ObservationLayout, plant: Plant, settings: NMPFCConfig) -> None:
        distance_path = settings.distance_path
        if distance_path not in DISTANCE_PATHS:
            raise ValueError(
                f"distance_path must be one of {DISTANCE_PATHS}, got {distance_path!r}"
            )
        model = plant.model
        self.layout = layout
        self.model = model
        self.robot_radius_m = plant.robot_radius_m
        self.desired_distance_m = settings.cost.desired_distance_m
        self.distance_path = distance_path
        self.detour_margin_m = settings.detour_margin_m if distance_path == "detour" else None
        self.planner = settings.planner
        self._measures_path_excess = settings.information_gate_m is not None
        self._boundary = (
            field_boundary_capsules(plant.field_width_m, plant.field_height_m)
            if settings.planner.field_boundary
            else np.zeros((0, CAPSULE_WIDTH))
        )
        """``(4, 5)`` the field's boundary walls in the world frame, for the planner's map
        (``PlannerConfig.field_boundary``; none when it is off)."""
        self.mate_speed_gate_mps = settings.mate_speed_gate_mps
        self.still_mate_speed_gate_mps = (
            settings.mate_speed_gate_mps
            if settings.still_mate_speed_gate_mps is None
            else settings.still_mate_speed_gate_mps
        )
        self.plan = RolloutPlan.build(
            model,
            settings.prediction_horizon,
            settings.control_horizon,
            plant.control_period_s,
            plant.physics_substeps,
        )
        self.rollout = RolloutConstants.build(self.plan, model)
        """The plan and the model as the compiled rollout (:func:`envs.kinematics.integrate`)
        takes them."""
        self.step_times_s = plant.control_period_s * np.arange(1, settings.prediction_horizon + 1)
        """Time of each predicted step after now (s)."""
        # The lag mixes the current velocity and the (clipped, then scaled-down) commands
        # convexly, so no predicted planar speed exceeds the larger of the two.
        self._max_command_speed = float(
            np.hypot(
                max(abs(model.lower[0]), abs(model.upper[0])),
                max(abs(model.lower[1]), abs(model.upper[1])),
            )
        )

    def decode(
        self, observations: NDArray[np.floating], remembered: PlannerCapsules | None = None
    ) -> Scene:
        """Decode observations ``(B, size)`` into a :class:`Scene`.

        Args:
            observations: the robots' flat observations.
            remembered: capsules the planner's map holds besides the observed ones, after them
                (:meth:`controllers.nmpfc.memory.ObstacleMemory.update`); the scene's
                ``capsules``, which the cost reads, are the observed ones alone.
        """
        obs = np.asarray(observations, dtype=np.float64)
        if obs.ndim != 2:
            raise ValueError(f"expected observations of shape (B, size), got {obs.shape}")
        finite = np.all(np.isfinite(obs), axis=1)
        if not finite.all():
            # Non-finite rows get a harmless all-zero decode so NaN never spreads into the
            # batch; the controller replaces their command with a stop.
            obs = np.where(finite[:, None], obs, 0.0)
        named = cast(dict[str, NDArray[np.float64]], self.layout.unpack(obs))

        cos_sin = named["self_heading"]
        heading = np.arctan2(cos_sin[:, 1], cos_sin[:, 0])
        c, s = np.cos(heading), np.sin(heading)
        vx, vy, omega = named["self_velocity"].T
        body_velocity = np.stack([c * vx + s * vy, c * vy - s * vx, omega], axis=1)
        previous_command = self.model.action_to_command(np.clip(named["last_action"], -1.0, 1.0))

        times = self.step_times_s[:, None]
        target_velocity = named["target_velocity"]
        target_now = named["target_position"]
        target_xy = target_now[:, None, :] + times * target_velocity[:, None, :]

        gather, count = _compaction(named["mate_mask"] > 0.5)
        mate_mask = (named["mate_mask"] > 0.5)[gather][:, :count]
        mate_velocity = named["mate_velocity"][gather][:, :count]
        # Each row's gate: the still-target one where the controller took the target as still
        # (it zeroes that target's velocity). A gate of 0 holds no mate still.
        still = still_targets(target_velocity)
        gate = np.where(still, self.still_mate_speed_gate_mps, self.mate_speed_gate_mps)
        slow = np.hypot(mate_velocity[..., 0], mate_velocity[..., 1]) < gate[:, None]
        mate_velocity = np.where(slow[..., None], 0.0, mate_velocity)
        mates_now = (
            named["mate_position"][gather][:, :count]
            + named["mate_age"][gather][:, :count, None] * mate_velocity
        )
        mates_xy = mates_now[:, None] + times[..., None] * mate_velocity[:, None]

        gather, count = _compaction(named["obstacle_mask"] > 0.5)
        capsule_mask = (named["obstacle_mask"] > 0.5)[gather][:, :count]
        capsules = named["obstacle_capsule"][gather][:, :count]

        blocked, detour_xy = self._detour(target_now, capsules, capsule_mask)
        onward = target_xy - detour_xy[:, None, :]
        remaining = np.where(blocked[:, None], np.hypot(onward[..., 0], onward[..., 1]), 0.0)
        anchor = np.where(blocked[:, None, None], detour_xy[:, None, :], target_xy)
        known = named["target_known"][:, 0] > 0.5
        if self.distance_path == "geodesic":
            reach = self._reach(body_velocity)
            map_capsules, map_mask = capsules, capsule_mask
            if remembered is not None:
                map_capsules = np.concatenate([capsules, remembered.capsules], axis=1)
                map_mask = np.concatenate([capsule_mask, remembered.mask & finite[:, None]], axis=1)
            if len(self._boundary):
                here = np.tile(named["self_position"], 2)
                boundary = np.repeat(self._boundary[None], obs.shape[0], axis=0)
                boundary[..., 0:4] -= here[:, None]
                map_capsules = np.concatenate([map_capsules, boundary], axis=1)
                map_mask = np.concatenate(
                    [map_mask, np.broadcast_to(finite[:, None], boundary.shape[:2])], axis=1
                )
            fields = build_fields(
                self.planner,
                target_now,
                map_capsules,
                map_mask,
                robot_radius_m=self.robot_radius_m,
                desired_distance_m=self.desired_distance_m,
                reach_m=np.where(known & finite, reach, -np.inf),
                mates_xy=mates_now,
                mates_velocity=mate_velocity,
                mate_mask=mate_mask,
            )
            field_values, field_sees = fields.values, fields.sees_target
            field_origin, field_shape, field_status = fields.origin, fields.shape, fields.status
            path_excess = np.zeros(obs.shape[0])
            if self._measures_path_excess:  # only the information gate reads it
                straight = np.abs(self.desired_distance_m - np.hypot(*target_now.T))
                here = fields.value(np.zeros((obs.shape[0], 1, 2)))[:, 0]
                path_excess = np.maximum(here - straight, 0.0)
        else:
            field_values = np.full((obs.shape[0], 1, 1), np.inf)
            field_sees = np.zeros((obs.shape[0], 1, 1), dtype=bool)
            field_origin = np.zeros((obs.shape[0], 2))
            field_shape = np.ones((obs.shape[0], 2), dtype=np.int64)
            field_status = np.zeros(obs.shape[0], dtype=np.int64)
            path_excess = np.zeros(obs.shape[0])

        return Scene(
            heading=heading,
            body_velocity=body_velocity,
            previous_command=previous_command,
            finite=finite,
            target_known=known,
            target_xy=target_xy,
            target_velocity=target_velocity,
            mates_now=mates_now,
            mates_xy=mates_xy,
            mate_mask=mate_mask,
            capsules=capsules,
            capsule_mask=capsule_mask,
            blocked=blocked,
            detour_xy=detour_xy,
            detour_remaining_m=remaining,
            attraction_anchor=anchor,
            field_values=field_values,
            field_sees=field_sees,
            field_origin=field_origin,
            field_shape=field_shape,
            field_status=field_status,
            path_excess_m=path_excess,
        )

    def _detour(
        self,
        target_xy: NDArray[np.float64],
        capsules: NDArray[np.float64],
        capsule_mask: NDArray[np.bool_],
    ) -> tuple[NDArray[np.bool_], NDArray[np.float64]]:
        """Which rows are blocked, and the detour point ``(B, 2)`` (the target where not)."""
        n = target_xy.shape[0]
        if self.detour_margin_m is None or capsules.shape[1] == 0:
            return np.zeros(n, dtype=bool), target_xy.copy()
        distance = np.hypot(target_xy[:, 0], target_xy[:, 1])
        toward = target_xy / np.maximum(distance, 1e-9)[:, None]
        # The robot only has to reach the ring, so only the way up to it matters.
        ring_xy = target_xy - self.desired_distance_m * toward
        way = np.concatenate([np.zeros((n, 2)), ring_xy], axis=1)
        gap = _segment_gap(way[:, None, :], capsules[..., :4]) - capsules[..., 4]
        outside_ring = distance > self.desired_distance_m
        blocking = capsule_mask & (gap < self.robot_radius_m) & outside_ring[:, None]
        blocked = np.any(blocking, axis=1)
        if not blocked.any():
            return blocked, target_xy.copy()

        clearance = capsule_clearance(np.zeros((n, 2)), capsules, self.robot_radius_m)
        nearest = np.argmin(np.where(blocking, clearance, np.inf), axis=1)
        capsule = capsules[np.arange(n), nearest]
        a, b, radius = capsule[:, 0:2], capsule[:, 2:4], capsule[:, 4]
        offset = (radius + self.robot_radius_m + self.detour_margin_m)[:, None]
        axis = b - a
        length = np.hypot(axis[:, 0], axis[:, 1])
        # A disc has no axis: go round it square to the line of sight instead.
        square = np.stack([-toward[:, 1], toward[:, 0]], axis=1)
        axis = np.where((length > 1e-9)[:, None], axis / np.maximum(length, 1e-9)[:, None], square)
        candidates = np.stack([a - offset * axis, b + offset * axis], axis=1)
        rest = target_xy[:, None] - candidates
        lengths = np.hypot(candidates[..., 0], candidates[..., 1]) + np.hypot(
            rest[..., 0], rest[..., 1]
        )
        detour_xy = candidates[np.arange(n), np.argmin(lengths, axis=1)]
        return blocked, np.where(blocked[:, None], detour_xy, target_xy)

    def reach_m(self, scene: Scene) -> NDArray[np.float64]:
        """``(B,)`` upper bound on how far each robot can move over the horizon (m)."""
        return self._reach(scene.body_velocity)

    def _reach(self, body_velocity: NDArray[np.float64]) -> NDArray[np.float64]:
        speed = np.maximum(
            np.hypot(body_velocity[:, 0], body_velocity[:, 1]), self._max_command_speed
        )
        return speed * self.step_times_s[-1]

    def obstacle_clearance_now(self, scene: Scene) -> NDArray[np.float64]:
        """``(B, K)`` clearance from the robot's surface to each obstacle slot now (m)."""
        return capsule_clearance(np.zeros((scene.size, 2)), scene.capsules, self.robot_radius_m)

    def robot_poses(self, scene: Scene, controls: NDArray[np.float64]) -> NDArray[np.float64]:
        """Predicted poses ``(B, C, Np, 3)`` for candidate controls ``(B, C, Nc, 3)``.

        Poses are ``[x, y, theta]`` relative to the robot's current position (world axes), as
        :func:`envs.kinematics.integrate` gives them.
        """
        poses = np.empty((*controls.shape[:2], self.plan.n_steps, 3))
        _candidate_poses_kernel(scene.heading, scene.body_velocity, controls, poses, *self.rollout)
        return poses


# Kernel arguments are separate rather than a RolloutConstants: numba types a NamedTuple
# argument field by field in Python on every call, arrays in C.
@njit(cache=True, error_model="numpy")
def _candidate_poses_kernel(
    heading: NDArray[np.float64],
    body_velocity: NDArray[np.float64],
    controls: NDArray[np.float64],
    poses: NDArray[np.float64],
    *rollout: Any,
) -> None:  # pragma: no cover - compiled
    """Each robot ``b``'s candidates ``controls[b]`` from its own state, into ``poses``."""
    constants = RolloutConstants(*rollout)
    pose = np.zeros(3)
    velocities = np.empty((poses.shape[2], 3))
    for b in range(controls.shape[0]):
        pose[2] = heading[b]
        for c in range(controls.shape[1]):
            integrate(pose, body_velocity[b], controls[b, c], constants, poses[b, c], velocities)
