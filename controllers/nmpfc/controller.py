"""The NMPFC policy: predictor + objective + iRprop-, behind the :class:`Controller` protocol.

One instance serves one robot (or a batch of robots, each row independent: decentralised, every
row sees only its own observation). Per call it decodes the observation, sets the
protection-zone weights from the clearances now, minimises eq. (1) over the ``Nc`` controls with
iRprop- warm-started from its previous solution shifted by one period, and applies the first
control. Build once, then step cheaply: the rollout plan and the compiled kernels are reused.

Search (``search`` status, through :meth:`NMPFC.predict`): when the CTE has no track of the
target (``target_known == 0``), the robot drives to a search goal (:mod:`controllers.search`:
its last estimate, then its share of a lattice over the field) with the same cost, the target
replaced by the goal and the covariance and position terms off, until anyone sees the target.

Safe stops instead of an optimised command (the zero command, counted in :attr:`NMPFC.stats`):

- ``no_target``: the CTE has no track of the target and no search goal was given (a bare
  :meth:`NMPFC.solve_batch`, or ``search=None``); the robot holds still.
- ``nonfinite_observation``: the observation holds NaN or inf. The controller does not raise,
  because one robot's corrupted message must not stop a team's episode; it stops that robot.
- ``nonfinite_solution``: the solver's cost or controls are not finite.
"""

from __future__ import annotations

import copy
from dataclasses import dataclass, fields, replace
from typing import Any, Protocol, cast

import numpy as np
from numpy.typing import NDArray

from controllers.nmpfc.config import NMPFCConfig
from controllers.nmpfc.cost import Objective
from controllers.nmpfc.memory import ObstacleMemory, PlannerCapsules
from controllers.nmpfc.model import Predictor, Scene
from controllers.nmpfc.solver import BatchObjective, shift_controls
from controllers.protocol import Policy, PredictCall, Prediction
from controllers.search import SearchMemory
from envs.config import EnvConfig
from envs.cost import TERM_KEYS
from envs.layout import ObservationLayout
from envs.plant import Plant
from envs.scenario import Scenario

STATUS_OK = "ok"
STATUS_SEARCH = "search"
STATUS_NO_TARGET = "no_target"
STATUS_NONFINITE_OBSERVATION = "nonfinite_observation"
STATUS_NONFINITE_SOLUTION = "nonfinite_solution"


@dataclass(frozen=True)
class SolveResult:
    """One robot's solve."""

    controls: NDArray[np.float64]
    """``(Nc, 3)`` robot-frame commands ``[v, vn, w]`` (m/s, m/s, rad/s); zeros on a safe stop."""
    action: NDArray[np.float32]
    """``(3,)`` the first control as a normalised action in ``[-1, 1]``."""
    cost: float
    """Cost of ``controls`` (NaN on a safe stop, where nothing was minimised)."""
    iterations: int
    """iRprop- iterations run (0 on a safe stop)."""
    status: str
    """``ok``, ``no_target``, ``nonfinite_observation`` or ``nonfinite_solution``."""


@dataclass(frozen=True)
class BatchSolveResult:
    """Solves of ``B`` robots; ``result[i]`` is robot ``i``'s :class:`SolveResult`."""

    controls: NDArray[np.float64]
    """``(B, Nc, 3)`` robot-frame commands (physical units)."""
    actions: NDArray[np.float32]
    """``(B, 3)`` first controls as normalised actions."""
    cost: NDArray[np.float64]
    """``(B,)`` cost of each row's controls (NaN on a safe stop)."""
    iterations: NDArray[np.int64]
    """``(B,)`` iRprop- iterations run per row."""
    status: tuple[str, ...]
    """Per-row status, as in :attr:`SolveResult.status`."""

    def __len__(self) -> int:
        return len(self.status)

    def __getitem__(self, index: int) -> SolveResult:
        return SolveResult(
            controls=self.controls[index],
            action=self.actions[index],
            cost=float(self.cost[index]),
            iterations=int(self.iterations[index]),
            status=self.status[index],
        )


@dataclass
class NMPFCStats:
    """Counters since the controller was built (rows of a batch count one each)."""

    solves: int = 0
    """Robot-solves requested."""
    fallbacks: int = 0
    """Rows answered with the safe stop instead of an optimised command (any reason)."""
    nonfinite: int = 0
    """Fallbacks caused by a non-finite observation, cost or control."""
    no_target: int = 0
    """Fallbacks caused by an unknown target (the robot holds still)."""


@dataclass(frozen=True, kw_only=True)
class NMPFCState:
    """What the NMPFC carries from one call to the next, one row per robot stream.

    :meth:`NMPFC.predict` takes and returns it as SB3's recurrent ``state``; a caller serving
    many streams keeps one state for all of them and hands each call the rows it needs
    (:meth:`take`, :meth:`put`).
    """

    warm_starts: NDArray[np.float64]
    """``(B, Nc, 3)`` the previous solutions shifted by one period (physical units); NaN rows
    start cold."""
    track_age_s: NDArray[np.float64]
    """``(B,)`` how long each row's track has been known (s)."""
    smoothed_target: NDArray[np.float64]
    """``(B, 2)`` low-passed world position of a still target (m; NaN: none yet)."""
    search: SearchMemory | None
    """Each row's search memory (``None`` when the controller does not search)."""
    obstacles: ObstacleMemory | None = None
    """Each row's memory of the static capsules it has observed (``None`` when
    ``NMPFCConfig.obstacle_memory`` is 0)."""

    @property
    def size(self) -> int:
        """Rows (streams) held."""
        return int(self.track_age_s.shape[0])

    def take(self, rows: NDArray[np.intp]) -> NMPFCState:
        """A copy of the given rows."""
        return NMPFCState(
            warm_starts=self.warm_starts[rows],
            track_age_s=self.track_age_s[rows],
            smoothed_target=self.smoothed_target[rows],
            search=None if self.search is None else _search_rows(self.search, rows),
            obstacles=None if self.obstacles is None else self.obstacles.copy(rows),
        )

    def put(self, rows: NDArray[np.intp], part: NMPFCState) -> None:
        """Write ``part`` (one row per entry of ``rows``) into the given rows, in place."""
        self.warm_starts[rows] = part.warm_starts
        self.track_age_s[rows] = part.track_age_s
        self.smoothed_target[rows] = part.smoothed_target
        if self.search is not None and part.search is not None:
            self.search.last_estimate[rows] = part.search.last_estimate
            self.search.visited[rows] = part.search.visited
        if self.obstacles is not None and part.obstacles is not None:
            self.obstacles.put(rows, part.obstacles)


def _search_rows(memory: SearchMemory, rows: NDArray[np.intp] | slice) -> SearchMemory:
    """A copy of ``memory`` holding the given rows (all of them with ``slice(None)``)."""
    out = copy.copy(memory)
    out.last_estimate = memory.last_estimate[rows].copy()
    out.visited = memory.visited[rows].copy()
    return out


class EnvLike(Protocol):
    """What :meth:`NMPFC.from_env` reads from the environment."""

    layout: ObservationLayout
    config: EnvConfig
    scenario: Scenario


class NMPFC(Policy):
    """Nonlinear model predictive formation controller of the paper, for one robot's view.

    :meth:`predict` (:class:`~controllers.protocol.Policy`'s) acts on one observation or a
    batch and threads an :class:`NMPFCState` as SB3's recurrent ``state``
    (:meth:`_predict_batch` says what it holds).

    Args:
        config: horizons, cost and optimiser settings.
        plant: the robots as the world runs them (:class:`envs.plant.Plant`: model, timing,
            radius, camera noise).
        layout: the observation layout of the environment the robot lives in.

    Raises:
        ValueError: a plant whose command bounds exclude the stop command, or direction starts
            faster than the plant's model allows.
    """

    def __init__(self, config: NMPFCConfig, plant: Plant, layout: ObservationLayout) -> None:
        super().__init__(layout.size)
        if not isinstance(plant, Plant):
            raise ValueError(f"NMPFC needs a Plant, got {type(plant).__name__}")
        model = plant.model
        if not (np.all(model.lower <= 0.0) and np.all(model.upper >= 0.0)):
            raise ValueError("Plant.model bounds must contain the zero (stop) command")
        limit = float(min(-model.lower[0], model.upper[0], -model.lower[1], model.upper[1]))
        if config.direction_start_speed_mps > limit:
            raise ValueError(
                f"NMPFCConfig.direction_start_speed_mps must be in [0, {limit}] for the plant's "
                f"model, got {config.direction_start_speed_mps!r}"
            )
        self.config = config
        self.plant = plant
        self.layout = layout
        self.predictor = Predictor(layout, plant, config)
        self.objective = Objective(
            params=config.expert_cost,
            noise=plant.noise,
            robot_radius_m=plant.robot_radius_m,
            prediction_start=config.prediction_start,
            field_resolution_m=config.planner.resolution_m,
            information_balance=config.information_balance,
            zones_predicted=config.zone_switch == "predicted",
        )
        self._settings = config.rprop
        self._lower = np.tile(model.lower, config.control_horizon)
        speed = config.direction_start_speed_mps
        directions = ((speed, 0.0, 0.0), (-speed, 0.0, 0.0), (0.0, speed, 0.0), (0.0, -speed, 0.0))
        self._moves = (
            np.tile(np.array(directions), config.control_horizon)
            if speed > 0
            else np.zeros((0, self._lower.size))
        )
        """``(D, Nc * 3)`` the direction starts, each move held over the control horizon."""
        self._upper = np.tile(model.upper, config.control_horizon)
        self._shear = (
            np.tile([0.0, 0.0, 1.0 / config.expert_cost.desired_distance_m], config.control_horizon)
            if config.orbit_coordinates
            else None
        )
        """``(Nc * 3,)`` the search's shear (orbit coordinates), or None."""
        self._stop_action = np.clip(model.command_to_action(np.zeros(3)), -1.0, 1.0).astype(
            np.float32
        )
        self._memory: NMPFCState | None = None
        self._target_velocity = layout.slices["target_velocity"]
        self._target_position = layout.slices["target_position"]
        self._self_position = layout.slices["self_position"]
        self._target_known = layout.slices["target_known"]
        self.stats = NMPFCStats()

    @classmethod
    def from_env(cls, env: EnvLike, **overrides: Any) -> NMPFC:
        """An NMPFC for ``env``: its plant (:meth:`Plant.from_env`), its reward's cost and a
        search lattice over its field.

        Args:
            env: the environment (reads ``env.layout``, ``env.config``, ``env.scenario``).
            **overrides: :class:`NMPFCConfig` fields to set instead of the env's values.
        """
        known = {f.name for f in fields(NMPFCConfig)}
        unknown = sorted(set(overrides) - known)
        if unknown:
            raise ValueError(f"NMPFCConfig has no field(s) {unknown}; fields: {sorted(known)}")
        values: dict[str, Any] = {"cost": env.config.reward.cost}
        values.update(overrides)
        return cls(NMPFCConfig(**values), Plant.from_env(env), env.layout)

    def reset(self, seed: int | None = None) -> None:
        """Forget the memory of the state-less calls (the NMPFC is deterministic: ``seed`` is
        unused)."""
        del seed
        self._memory = None

    def initial_state(self, size: int) -> NMPFCState:
        """The state of ``size`` fresh streams: cold starts, no track, nothing searched,
        no capsule remembered."""
        search = (
            None
            if self.config.search is None
            else SearchMemory(
                self.config.search,
                size,
                self.plant.robot_radius_m,
                (self.plant.field_width_m, self.plant.field_height_m),
            )
        )
        return NMPFCState(
            warm_starts=np.full((size, self.config.control_horizon, 3), np.nan),
            track_age_s=np.zeros(size),
            smoothed_target=np.full((size, 2), np.nan),
            search=search,
            obstacles=(
                ObstacleMemory(self.config.obstacle_memory, size)
                if self.config.obstacle_memory
                else None
            ),
        )

    def _predict_batch(self, call: PredictCall) -> Prediction:
        """The normalised actions ``(B, 3)`` of :meth:`Policy.predict` and the
        :class:`NMPFCState` to pass to the next call (SB3's recurrent ``state``).

        A row's state is its warm start (the previous solution shifted by one period), the age
        of its track, the smoothed position of a still target, its search memory and its
        memory of the static capsules it has observed (``obstacle_memory``). Given a
        ``state`` (from :meth:`initial_state` or a previous call, one row per observation row),
        the call is a pure function of the observations and that state. Without one, the
        controller keeps the state itself between calls, for callers that do not thread it;
        it holds as many rows as the first call had, until :meth:`reset`. ``episode_start``
        rows start fresh. ``deterministic`` is accepted for SB3 compatibility: the NMPFC is
        always deterministic.

        Raises:
            ValueError: a ``state`` that is not an :class:`NMPFCState` with one row per
                observation row.
        """
        observations, state, episode_start = call.observations, call.state, call.episode_start
        size = observations.shape[0]
        own = state is None
        if own:
            if self._memory is None:
                self._memory = self.initial_state(size)
            state = self._memory
        if not isinstance(state, NMPFCState):
            raise ValueError(
                "state must be an NMPFCState (from initial_state or a previous call), got "
                f"{type(state).__name__}"
            )
        if state.size != size:
            source = "the memory of the state-less calls" if own else "state"
            raise ValueError(
                f"{source} holds {state.size} rows but the observations hold {size}: pass one "
                "NMPFCState row per observation row (initial_state), or reset() first"
            )
        fresh = np.zeros(size, dtype=bool) if episode_start is None else episode_start
        warm = np.where(fresh[:, None, None], np.nan, state.warm_starts)
        age = np.where(fresh, 0.0, state.track_age_s)
        smoothed = np.where(fresh[:, None], np.nan, state.smoothed_target)
        memory = None if state.search is None else _search_rows(state.search, slice(None))
        search = None if memory is None else self._search_goals(memory, observations, fresh)
        obstacles = None if state.obstacles is None else state.obstacles.copy()
        remembered = None if obstacles is None else self._remember(obstacles, observations, fresh)
        batch, still, next_age, next_smoothed = self.still_target(observations, age, smoothed)
        result = self.solve_batch(
            batch, warm, search=search, still_target=still, remembered=remembered
        )
        # After a safe stop there is no plan worth continuing: such rows start cold next time.
        planned = np.array([status in (STATUS_OK, STATUS_SEARCH) for status in result.status])
        following = NMPFCState(
            warm_starts=np.where(planned[:, None, None], shift_controls(result.controls), np.nan),
            track_age_s=next_age,
            smoothed_target=smoothed if next_smoothed is None else next_smoothed,
            search=memory,
            obstacles=obstacles,
        )
        if own:
            self._memory = following
        return result.actions, following

    def _search_goals(
        self, memory: SearchMemory, observations: NDArray[np.floating], fresh: NDArray[np.bool_]
    ) -> NDArray[np.float64]:
        """Each row's search goal relative to the robot (NaN where the target is known), from
        the search ``memory`` (updated in place)."""
        memory.forget(fresh)
        named, finite = self._unpack_finite(observations)
        goals = memory.goals(
            named["self_position"],
            named["target_known"][:, 0] > 0.5,
            named["target_position"],
            named["mate_position"],
            named["mate_mask"] > 0.5,
            named["obstacle_capsule"],
            named["obstacle_mask"] > 0.5,
        )
        return np.where(finite[:, None], goals, np.nan)

    def _unpack_finite(
        self, observations: NDArray[np.floating]
    ) -> tuple[dict[str, NDArray[np.float64]], NDArray[np.bool_]]:
        """The observations' named fields (non-finite rows read as zeros) and which rows are
        finite."""
        obs = np.asarray(observations, dtype=np.float64)
        finite = np.all(np.isfinite(obs), axis=1)
        named = cast(
            dict[str, NDArray[np.float64]], self.layout.unpack(np.where(finite[:, None], obs, 0.0))
        )
        return named, finite

    def _remember(
        self,
        memory: ObstacleMemory,
        observations: NDArray[np.floating],
        fresh: NDArray[np.bool_],
    ) -> PlannerCapsules | None:
        """Merge each finite row's observed static capsules into ``memory`` (updated in place,
        ``fresh`` rows emptied first) and return what the planner's map adds."""
        memory.forget(fresh)
        named, finite = self._unpack_finite(observations)
        return memory.update(
            named["self_position"],
            named["obstacle_capsule"],
            named["obstacle_velocity"],
            named["obstacle_mask"] > 0.5,
            finite,
        )

    def solve(
        self, observation: NDArray[np.floating], warm_start: NDArray[np.float64] | None = None
    ) -> SolveResult:
        """Solve for one robot's observation ``(size,)``; the controller's memory is untouched.

        Args:
            observation: the robot's flat observation.
            warm_start: ``(Nc, 3)`` controls to start from (physical units), such as
                :func:`~controllers.nmpfc.solver.shift_controls` of the previous solution;
                ``None`` starts cold.
        """
        warm = None if warm_start is None else np.asarray(warm_start, dtype=np.float64)[None]
        return self.solve_batch(np.asarray(observation)[None], warm)[0]

    def solve_batch(
        self,
        observations: NDArray[np.floating],
        warm_starts: NDArray[np.float64] | None = None,
        search: NDArray[np.float64] | None = None,
        still_target: NDArray[np.bool_] | None = None,
        remembered: PlannerCapsules | None = None,
    ) -> BatchSolveResult:
        """Solve ``B`` robots' observations ``(B, size)`` in one vectorised call.

        Each row is solved as :meth:`solve` would solve it alone.

        Args:
            observations: the robots' flat observations.
            warm_starts: ``(B, Nc, 3)`` controls to start from (physical units); ``None``, or
                a row holding NaN, starts cold from the last command held. With
                ``start_from_stop`` the stop command is a second start.
            search: ``(B, 2)`` search goals relative to each robot (m), used by the rows whose
                target is unknown (status ``search``); ``None``, or a NaN row, stops those rows
                (status ``no_target``).
            still_target: ``(B,)`` rows whose target is taken as still whatever its speed
                (besides those below ``target_speed_gate_mps``).
            remembered: capsules each row's planner maps besides the observed ones
                (:meth:`ObstacleMemory.update`); ``None``: the observed ones alone.
        """
        nc = self.config.control_horizon
        observations = np.asarray(observations)
        searching = np.zeros(observations.shape[0], dtype=bool)
        if search is not None:
            searching = np.all(np.isfinite(search), axis=1)
            if searching.any():
                observations = self._with_search_goals(observations, search, searching)
        scene = self.predictor.decode(
            self._gate_target_velocity(observations, still_target), remembered
        )
        n = scene.size
        searching &= scene.finite
        controls = np.zeros((n, nc, 3))
        cost = np.full(n, np.nan)
        iterations = np.zeros(n, dtype=np.int64)
        status = np.full(n, STATUS_OK, dtype=object)
        status[~scene.target_known] = STATUS_NO_TARGET
        status[searching] = STATUS_SEARCH
        status[~scene.finite] = STATUS_NONFINITE_OBSERVATION

        active = np.flatnonzero((status == STATUS_OK) | (status == STATUS_SEARCH))
        if active.size:
            # Selecting every row would only copy the scene.
            sub = scene if active.size == n else scene.rows(active)
            warm = None if warm_starts is None else np.asarray(warm_starts)[active]
            x, value, iters = self._minimise(sub, warm, searching[active])
            if self._shear is not None:
                # Back from the sheared coordinates a bound can be off by a rounding error.
                x = np.clip(x, self._lower, self._upper)
            solved = x.reshape(-1, nc, 3)
            good = np.isfinite(value) & np.all(np.isfinite(x), axis=1)
            controls[active[good]] = solved[good]
            cost[active[good]] = value[good]
            iterations[active] = iters
            status[active[~good]] = STATUS_NONFINITE_SOLUTION

        stops = (status != STATUS_OK) & (status != STATUS_SEARCH)
        planned = np.clip(self.plant.model.command_to_action(controls[:, 0]), -1.0, 1.0)
        actions = np.where(stops[:, None], self._stop_action, planned).astype(np.float32)
        nonfinite = int(
            np.sum(np.isin(status, (STATUS_NONFINITE_OBSERVATION, STATUS_NONFINITE_SOLUTION)))
        )
        self.stats.solves += n
        self.stats.fallbacks += int(stops.sum())
        self.stats.nonfinite += nonfinite
        self.stats.no_target += int(np.sum(status == STATUS_NO_TARGET))
        return BatchSolveResult(controls, actions, cost, iterations, tuple(status.tolist()))

    def _with_search_goals(
        self,
        observations: NDArray[np.floating],
        goals: NDArray[np.float64],
        searching: NDArray[np.bool_],
    ) -> NDArray[np.floating]:
        """Observations whose searching rows hold their goal as a known, still target."""
        out = np.array(observations, copy=True)
        slices = self.layout.slices
        rows = np.flatnonzero(searching)
        out[rows, slices["target_position"]] = goals[rows]
        out[rows, slices["target_velocity"]] = 0.0
        out[rows, slices["target_known"]] = 1.0
        return out

    def still_target(
        self,
        batch: NDArray[np.floating],
        track_age_s: NDArray[np.float64],
        smoothed: NDArray[np.float64] | None,
    ) -> tuple[
        NDArray[np.floating], NDArray[np.bool_], NDArray[np.float64], NDArray[np.float64] | None
    ]:
        """The still-target logic of :meth:`predict`, for callers that keep its memory.

        Args:
            batch: observations ``(B, size)``.
            track_age_s: ``(B,)`` how long each row's track has been known before this call (s).
            smoothed: ``(B, 2)`` the low-passed world position of each row's target (NaN or
                None: none yet).

        Returns:
            The observations with still rows' target position smoothed, which rows are taken
            as still, and the track ages and smoothed positions to pass next time.
        """
        known = np.asarray(batch[:, self._target_known] > 0.5).reshape(-1)
        velocity = np.asarray(batch[:, self._target_velocity], dtype=np.float64)
        still = known & (
            (track_age_s < self.config.track_settle_s)
            | (np.hypot(velocity[:, 0], velocity[:, 1]) < self.config.target_speed_gate_mps)
        )
        next_age = np.where(known, track_age_s + self.plant.control_period_s, 0.0)
        time_constant = self.config.still_target_smoothing_s
        if time_constant <= 0.0:
            return batch, still, next_age, smoothed
        own = np.asarray(batch[:, self._self_position], dtype=np.float64)
        target = own + np.asarray(batch[:, self._target_position], dtype=np.float64)
        if smoothed is None:
            smoothed = np.full_like(target, np.nan)
        period = self.plant.control_period_s
        alpha = period / (time_constant + period)
        restart = ~still[:, None] | ~np.isfinite(smoothed)
        smoothed = np.where(restart, target, smoothed + alpha * (target - smoothed))
        if not still.any():
            return batch, still, next_age, smoothed
        out = np.array(batch, copy=True)
        out[still, self._target_position] = (smoothed - own)[still]
        return out, still, next_age, smoothed

    def _gate_target_velocity(
        self, observations: NDArray[np.floating], still_target: NDArray[np.bool_] | None
    ) -> NDArray[np.floating]:
        """``observations`` with the target velocity zeroed in rows taken as a still target."""
        obs = np.asarray(observations)
        velocity = obs[:, self._target_velocity]
        still = np.hypot(velocity[:, 0], velocity[:, 1]) < self.config.target_speed_gate_mps
        if still_target is not None:
            still |= np.asarray(still_target, dtype=bool)
        if not still.any():
            return obs
        gated = obs.copy()
        gated[still, self._target_velocity] = 0.0
        return gated

    def cost(self, observation: NDArray[np.floating], controls: NDArray[np.float64]) -> float:
        """The cost the solver minimises, for any controls ``(Nc, 3)`` (robot frame, SI units).

        Eq. (1) is evaluated on the observation as decoded, whether or not the target is known;
        a non-finite observation gives NaN.
        """
        return float(self.costs(observation, np.asarray(controls)[None])[0])

    def costs(
        self, observation: NDArray[np.floating], candidates: NDArray[np.float64]
    ) -> NDArray[np.float64]:
        """:meth:`cost` of many candidates ``(..., Nc, 3)`` at once, ``(...)``."""
        obs = np.asarray(observation, dtype=np.float64)[None]
        candidates = np.asarray(candidates, dtype=np.float64)
        points = candidates.reshape(1, -1, self._lower.size)
        if not np.all(np.isfinite(obs)):
            return np.full(candidates.shape[:-2], np.nan)
        scene = self.predictor.decode(self._gate_target_velocity(obs, None))
        values = self._batch_objective(scene)(points)[0]
        return values.reshape(candidates.shape[:-2])

    def _batch_objective(
        self, scene: Scene, searching: NDArray[np.bool_] | None = None
    ) -> BatchObjective:
        """The objective over flat controls ``(B, C, Nc * 3)`` for the decoded ``scene``;
        ``searching`` rows drive to their goal, without the covariance and position terms."""
        pruned, weights = self._weighted_scene(scene, searching)
        nc = self.config.control_horizon

        def objective(points: NDArray[np.float64]) -> NDArray[np.float64]:
            controls = points.reshape(*points.shape[:2], nc, 3)
            poses = self.predictor.robot_poses(pruned, controls)
            return self.objective.evaluate(pruned, weights, poses, controls)

        return objective

    def _weighted_scene(
        self, scene: Scene, searching: NDArray[np.bool_] | None
    ) -> tuple[Scene, NDArray[np.float64]]:
        """The scene cut to the obstacles that can matter, and the weights ``(B, 7)`` after the
        protection-zone switch, C off where the way to the ring is still long
        (:attr:`NMPFCConfig.information_gate_m`), C and P off in ``searching`` rows (the goal
        is no target: there is nothing to see from it or to trail behind)."""
        clearance = self.predictor.obstacle_clearance_now(scene)
        weights = self.objective.weights(scene, clearance)
        gate = self.config.information_gate_m
        if gate is not None:
            weights[scene.path_excess_m > gate, TERM_KEYS.index("C")] = 0.0
        effort = self.config.still_effort_weight
        if effort is not None:
            still = scene.target_still
            weights[still, TERM_KEYS.index("CE")] = effort
            previous = np.where(still[:, None], 0.0, scene.previous_command)
            scene = replace(scene, previous_command=previous)
        if searching is not None and searching.any():
            terms = np.array([TERM_KEYS.index("C"), TERM_KEYS.index("P")])
            weights[np.ix_(np.flatnonzero(searching), terms)] = 0.0
        relevant = self.objective.relevant_obstacles(clearance, self.predictor.reach_m(scene))
        return scene.keep_obstacles(relevant), weights

    def _minimise(
        self,
        scene: Scene,
        warm_starts: NDArray[np.float64] | None,
        searching: NDArray[np.bool_] | None = None,
    ) -> tuple[NDArray[np.float64], NDArray[np.float64], int]:
        """Run iRprop- from the warm start (or the last command held), the stop and the best
        direction start, in one compiled call (:meth:`Objective.minimise`).

        The direction starts are screened by their cost alone (one evaluation each) and only
        the best of them is a start: most of their benefit at a fraction of the work.
        """
        held = np.tile(scene.previous_command, self.config.control_horizon)
        first = held
        if warm_starts is not None:
            warm = np.asarray(warm_starts, dtype=np.float64).reshape(scene.size, -1)
            first = np.where(np.all(np.isfinite(warm), axis=1, keepdims=True), warm, held)
        chosen = [first, np.zeros_like(first)] if self.config.start_from_stop else [first]
        pruned, weights = self._weighted_scene(scene, searching)
        x, value = self.objective.minimise(
            pruned,
            weights,
            self.predictor.rollout,
            np.stack(chosen, axis=1),
            self._moves,
            self._lower,
            self._upper,
            self._settings,
            analytic=self.config.gradient == "analytic",
            shear=self._shear,
        )
        return x, value, self._settings.iterations
