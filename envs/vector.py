"""Many worlds at once: :class:`BatchedTargetTracking`, and the team as one SB3 ``VecEnv``.

## BatchedTargetTracking
``num_envs`` independent worlds of one scenario in one object, stepped together: every pymunk
space in one compiled loop (:class:`envs.physics.WorldBatch`), then sensing, RTDB, CTE, reward
and observation of every world in one compiled call (:func:`envs.batch.perceive_and_score`).
World ``i`` of ``reset(seed=s)`` plays exactly as ``TargetTrackingEnv`` reset with seed
``s + i``, bit for bit, including its later episodes (each world keeps its own generator, as
the single env keeps its own across ``reset()`` calls without a seed).

- ``reset(seed=None)`` returns observations ``(num_envs, n_robots, obs_size)`` float32 and
  infos.
- ``step(actions)`` takes ``(num_envs, n_robots, 3)`` normalised actions and returns
  observations, rewards ``(num_envs, n_robots)``, terminations and truncations
  ``(num_envs, n_robots)`` bool, and infos: a dict of arrays with leading axes
  ``(num_envs, n_robots)`` keyed by the single env's flat info names (:data:`INFO_KEYS`).
- **Autoreset: Gymnasium 1.x's same-step mode.** A world whose episode ends in a step is reset
  within that step: the observation returned for it is the first of its next episode, its last
  observation is in ``infos["final_obs"]`` (``(num_envs, n_robots, obs_size)``, rows valid
  where the mask ``infos["_final_obs"]`` ``(num_envs,)`` is true; both keys appear only on
  steps where some world ended), and its last global state in ``infos["final_state"]``
  (``(num_envs, state_size)``, same mask), for bootstrapping a centralised critic at a
  timeout. Rewards, dones and every other info array are those of the
  step just taken, so for a finished world they describe its final step, not the reset.
- ``state()`` returns every world's global state ``(num_envs, state_layout.size)`` float32,
  row ``i`` equal to world ``i``'s ``TargetTrackingEnv.state()`` (:mod:`envs.state`).
- Scenarios with random obstacles draw them per world, from that world's generator.
- ``RewardConfig.terminate_on_contact`` (robots leaving a world one by one) is not supported:
  a world has a fixed number of rows.

## SB3 through SuperSuit

SuperSuit's ``pettingzoo_env_to_vec_env_v1`` turns the N robots of a ParallelEnv into N rows of a
vector env, so one SB3 policy drives every robot (parameter sharing); ``concat_vec_envs_v1``
stacks several copies. Three gaps between SuperSuit 3.11 and SB3 2.x are closed here:

- SB3 calls ``env.seed(seed)`` when an algorithm is given a seed, which SuperSuit's
  ``ConcatVecEnv`` lacks: the seed is kept and passed to the next ``reset``.
- Timeouts: the env marks a truncation with ``infos["TimeLimit.truncated"]`` and SuperSuit adds
  the ``terminal_observation``, so SB3 bootstraps timeouts instead of treating them as terminal.
  But at an automatic reset SuperSuit's ``MarkovVectorEnv`` merges the reset's infos over the
  last step's, and the reset's infos carry every key (``TimeLimit.truncated`` False among them,
  so that tensor libraries can build their specs at reset): :class:`StepInfosVecEnv` keeps the
  last step's infos instead. The plain SuperSuit chain loses the timeout flag; use
  :func:`make_sb3_vec_env`.
- Episode statistics: SB3's ``VecMonitor`` is on top, so ``ep_info_buffer`` and
  ``rollout/ep_rew_mean`` (per robot: every robot is an SB3 environment) are logged.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import numpy as np
import supersuit as ss
from gymnasium import spaces
from gymnasium.utils import seeding
from numba.typed import List
from numpy.typing import NDArray
from stable_baselines3.common.vec_env import VecEnv, VecMonitor
from supersuit.vector.markov_vector_wrapper import MarkovVectorEnv
from supersuit.vector.sb3_vector_wrapper import SB3VecEnvWrapper

from envs.batch import (
    Outputs,
    Scoring,
    Sharing,
    WorldState,
    draw_period,
    perceive_and_score,
)
from envs.config import EnvConfig
from envs.cost import TERM_KEYS
from envs.cte import CooperativeTargetEstimator
from envs.env import TargetTrackingEnv, draw_start
from envs.info_keys import CONTACT_KINDS
from envs.info_keys import INFO_KEYS as INFO_KEYS  # the batched infos' keys: the single env's
from envs.physics import World, WorldBatch
from envs.scenario import Scenario


class BatchedTargetTracking:
    """``num_envs`` worlds of one scenario, stepped together; see the module docstring.

    Args:
        scenario: registered name or Scenario.
        num_envs: number of worlds.
        config: environment configuration (every world shares it); its
            ``cte.linear_algebra`` chooses the filters' algebra, as in the single env.
    """

    def __init__(
        self,
        scenario: str | Scenario = "paper_wall",
        num_envs: int = 1,
        config: EnvConfig | None = None,
    ) -> None:
        if isinstance(num_envs, bool) or not isinstance(num_envs, int | np.integer) or num_envs < 1:
            raise ValueError(f"num_envs must be an integer of at least 1, got {num_envs!r}")
        # The single env validates the arguments and holds the constants every world shares.
        template = TargetTrackingEnv(scenario=scenario, config=config)
        config = template.config
        if config.reward.terminate_on_contact:
            raise ValueError(
                "RewardConfig.terminate_on_contact is not supported by BatchedTargetTracking: "
                "a world keeps all its robots until its episode ends"
            )
        self.scenario = template.scenario
        self.config = config
        self.num_envs = e = int(num_envs)
        self.n_robots = n = template.n_robots
        self.layout = template.layout
        self.max_steps = template.max_steps
        self.possible_agents = list(template.possible_agents)
        self.observation_space = spaces.Box(-np.inf, np.inf, (self.layout.size,), np.float32)
        """One robot's observation space (every row of every world)."""
        self.action_space = spaces.Box(-1.0, 1.0, (3,), np.float32)
        """One robot's action space."""
        self.state_layout = template.state_layout
        self.state_space = template.state_space
        """One world's state space (every row of :meth:`state`)."""
        self._template = template
        self._batch = WorldBatch(self.scenario, config, e)
        self._generators: list[np.random.Generator] = [seeding.np_random(None)[0] for _ in range(e)]
        self._random_walk = self.scenario.target_motion.kind == "random_walk"
        motion = self.scenario.target_motion
        self._walk_std = motion.accel_std_mps2 * config.control_period_s
        history = config.rtdb.latency_steps + 1
        self._alive = np.ones((e, n), dtype=bool)
        self._all = np.ones(e, dtype=bool)
        self._actions = np.zeros((e, n, 3))
        self._walk_noise = np.zeros((e, 2))
        self._draws = np.zeros((e, n, 2))
        self._message_draws = np.zeros((e, n, n))
        self._previous_command = np.zeros((e, n, 3))
        self._last_action = np.zeros((e, n, 3))
        self._sharing = Sharing(
            head=np.zeros(e, dtype=np.int64),
            history=_zero_publications((e, history), n, np.zeros((e, history))),
            board=_zero_publications((e, n), n, np.zeros((e, n, n))),
            fresh=np.zeros((e, n, n), dtype=bool),
        )
        self._tracks = (
            np.zeros((e, n), dtype=bool),
            np.zeros((e, n, 4)),
            np.zeros((e, n, 4, 4)),
            np.zeros((e, n)),
        )
        """:attr:`envs.cte.CooperativeTargetEstimator.track` of every world."""
        # The filter matrices as the single env's estimator builds them.
        self._filter_model = CooperativeTargetEstimator(
            n, config.cte, config.control_period_s
        ).model
        self._out = Outputs(
            measured_distance=np.zeros((e, n)),
            measured_position=np.zeros((e, n, 2)),
            measured_covariance=np.zeros((e, n, 2, 2)),
            terms=np.zeros((e, n, len(TERM_KEYS))),
            clearance=np.zeros((e, n, 0)),
            target_distance=np.zeros((e, n)),
            merged_covariance_det=np.zeros(e),
            observation=np.zeros((e, n, self.layout.size), dtype=np.float32),
            reward=np.zeros((e, n)),
        )
        self._scoring = tuple(
            Scoring(
                noise_coefficients=template._noise_coefficients,
                noise_enabled=config.sensor.noise_enabled,
                drop_probability=config.rtdb.drop_probability,
                robot_radius_m=self.scenario.robot_radius_m,
                cost_constants=template._cost_constants,
                single_robot_determinant=template._single_robot_determinant,
                cost_scale=config.reward.cost_scale,
                contact_penalty=config.reward.contact_penalty,
                offsets=template._field_offsets,
                mate_index=template._mate_index,
                max_unseen_time_s=config.max_time_since_seen_s,
            )
        )
        self._started = False

    # -- the batched API ---------------------------------------------------------------------

    def reset(
        self, seed: int | Sequence[int] | None = None
    ) -> tuple[NDArray[np.float32], dict[str, NDArray[Any]]]:
        """Reset every world: world ``i`` is seeded with ``seed + i``, or with ``seed[i]`` for a
        sequence of ``num_envs`` seeds (fresh entropy for None)."""
        if seed is None or isinstance(seed, int | np.integer) and not isinstance(seed, bool):
            seeds = [None if seed is None else int(seed) + i for i in range(self.num_envs)]
        elif (
            isinstance(seed, Sequence)
            and len(seed) == self.num_envs
            and all(isinstance(s, int | np.integer) and not isinstance(s, bool) for s in seed)
        ):
            seeds = [int(s) for s in seed]
        else:
            raise ValueError(
                f"seed must be an integer, None, or {self.num_envs} integers, got {seed!r}"
            )
        if any(s is not None and s < 0 for s in seeds):
            raise ValueError(f"reset seeds must be non-negative, got {seed!r}")
        self._generators = [seeding.np_random(s)[0] for s in seeds]
        self._generator_list = List(self._generators)
        self._reset_worlds(self._all)
        self._started = True
        return self._out.observation.copy(), self._infos(
            np.zeros((self.num_envs, self.n_robots), bool)
        )

    def step(
        self, actions: NDArray[np.floating]
    ) -> tuple[
        NDArray[np.float32],
        NDArray[np.float64],
        NDArray[np.bool_],
        NDArray[np.bool_],
        dict[str, NDArray[Any]],
    ]:
        """Step every world with ``actions`` ``(num_envs, n_robots, 3)`` (clipped to [-1, 1])."""
        if not self._started:
            raise RuntimeError("call reset() before step()")
        self._validate_actions(actions)
        draw_period(
            self._generator_list,
            self._random_walk,
            self._walk_std,
            self._walk_noise,
            self._draws,
            self._message_draws,
        )
        self._last_action[:] = self._actions
        self._batch.step(self._actions, self._alive, self._walk_noise, self._all)
        self._perceive(self._all, first=False)
        rewards = self._out.reward.copy()
        truncated = np.repeat(
            (self._batch.step_count >= self.max_steps)[:, None], self.n_robots, axis=1
        )
        terminated = np.zeros_like(truncated)
        infos = self._infos(truncated & ~terminated)
        done: NDArray[np.bool_] = np.asarray(truncated.any(axis=1))
        if done.any():
            final = np.zeros_like(self._out.observation)
            final[done] = self._out.observation[done]
            infos["final_obs"] = final
            infos["_final_obs"] = done
            final_state = np.zeros((self.num_envs, self.state_layout.size), dtype=np.float32)
            # As the single env's state() after its last step: no robot is active any more.
            final_state[done] = self._state(np.zeros_like(self._alive))[done]
            infos["final_state"] = final_state
            self._reset_worlds(done)
        return self._out.observation.copy(), rewards, terminated, truncated, infos

    def state(self) -> NDArray[np.float32]:
        """Every world's true state ``(num_envs, state_layout.size)`` float32 (:mod:`envs.state`):
        row ``i`` is world ``i``'s ``TargetTrackingEnv.state()``, for centralised critics."""
        if not self._started:
            raise RuntimeError("call reset() before state()")
        return self._state(self._alive)

    def _state(self, active: NDArray[np.bool_]) -> NDArray[np.float32]:
        batch = self._batch
        time_left_s = (self.max_steps - batch.step_count) * self.config.control_period_s
        return self.state_layout.build_batch(batch, active, time_left_s)

    @property
    def step_count(self) -> NDArray[np.int64]:
        """``(num_envs,)`` steps taken in each world's current episode."""
        return self._batch.step_count.copy()

    def close(self) -> None:
        """Nothing to release: the worlds are dropped with the object."""

    # -- internals ---------------------------------------------------------------------------

    def _validate_actions(self, actions: NDArray[np.floating]) -> None:
        shape = (self.num_envs, self.n_robots, 3)
        try:
            given = np.asarray(actions)
        except (TypeError, ValueError):
            raise ValueError(f"actions must be a numeric array of shape {shape}") from None
        # Refused by kind rather than cast, as TargetTrackingEnv does: numpy would parse strings,
        # drop imaginary parts and turn bools into 0 and 1.
        if given.dtype.kind not in "fiu":
            raise ValueError(f"actions must be a numeric array of real numbers, not {given.dtype}")
        values = given.astype(np.float64, copy=False)
        if values.shape != shape:
            raise ValueError(f"actions must have shape {shape}, got {values.shape}")
        finite = np.isfinite(values)
        if not finite.all():
            world, robot = np.argwhere(~finite.all(axis=2))[0].tolist()
            raise ValueError(
                f"actions[{world}, {robot}] has NaN or infinite entries: {values[world, robot]}"
            )
        np.clip(values, -1.0, 1.0, out=self._actions)

    def _reset_worlds(self, which: NDArray[np.bool_]) -> None:
        """Build new worlds where ``which`` is true, as ``TargetTrackingEnv.reset`` builds its
        world, and compute their first observations."""
        batch = self._batch
        for index in np.flatnonzero(which).tolist():
            generator = self._generators[index]
            robot_xy, robot_theta, discs = draw_start(self.scenario, generator)
            world = World(self.scenario, self.config, robot_xy, robot_theta, discs, generator)
            batch.install(index, world)
            generator.standard_normal(out=self._draws[index])
        if self._out.clearance.shape[2] != batch.capsules.shape[1]:
            shape = (self.num_envs, self.n_robots, batch.capsules.shape[1])
            self._out = self._out._replace(clearance=np.zeros(shape))
        self._last_action[which] = 0.0
        self._previous_command[which] = 0.0
        batch.see(self._alive, which)
        self._perceive(which, first=True)

    def _perceive(self, which: NDArray[np.bool_], first: bool) -> None:
        batch = self._batch
        perceive_and_score(
            which,
            first,
            tuple(getattr(batch, name) for name in WorldState._fields),
            (
                self._previous_command,
                self._last_action,
                self._alive,
                self._draws,
                self._message_draws,
            ),
            tuple(self._sharing),
            self._tracks,
            self._filter_model,
            self.config.cte.closed_form,
            self._scoring,
            tuple(self._out),
        )

    def _infos(self, time_limit_truncated: NDArray[np.bool_]) -> dict[str, NDArray[Any]]:
        batch, shape = self._batch, (self.num_envs, self.n_robots)
        infos: dict[str, NDArray[Any]] = {
            f"cost_{key}": self._out.terms[:, :, t].copy() for t, key in enumerate(TERM_KEYS)
        }
        for k, kind in enumerate(CONTACT_KINDS):
            infos[f"contacts_{kind}"] = batch.contacts[:, :, k].copy()
        infos["distance_to_target_m"] = self._out.target_distance.copy()
        infos["merged_covariance_det"] = np.repeat(
            self._out.merged_covariance_det[:, None], self.n_robots, axis=1
        )
        infos["target_visible"] = batch.visible.copy()
        infos["time_s"] = np.broadcast_to(batch.time_s[:, None], shape).copy()
        infos["TimeLimit.truncated"] = time_limit_truncated
        return infos


class StepInfosVecEnv(MarkovVectorEnv):
    """SuperSuit's robots-as-rows vector env, keeping the last step's infos at an auto-reset."""

    def __init__(self, par_env: Any) -> None:
        super().__init__(par_env)
        self._stepping = False

    def step(self, actions: Any) -> Any:
        self._stepping = True
        try:
            return super().step(actions)
        finally:
            self._stepping = False

    def reset(self, seed: int | None = None, options: dict[str, Any] | None = None) -> Any:
        observations, infos = super().reset(seed=seed, options=options)
        if self._stepping:
            # SuperSuit merges these over the final step's infos; an empty dict leaves them be.
            return observations, [{} for _ in infos]
        return observations, infos


class SeededSB3VecEnv(SB3VecEnvWrapper):
    """SuperSuit's SB3 wrapper with SB3's ``seed`` then ``reset`` protocol."""

    def __init__(self, venv: Any) -> None:
        super().__init__(venv)
        self._next_seed: int | None = None

    def seed(self, seed: int | None = None) -> Sequence[int | None]:  # type: ignore[override]
        self._next_seed = seed
        return [None if seed is None else seed + i for i in range(self.num_envs)]

    def reset(self, seed: int | None = None, options: dict[str, Any] | None = None) -> np.ndarray:
        seed = self._next_seed if seed is None else seed
        self._next_seed = None
        observations, self.reset_infos = self.venv.reset(seed=seed, options=options)
        return observations


def make_sb3_vec_env(
    scenario: str | Scenario = "paper_wall",
    num_envs: int = 1,
    config: EnvConfig | None = None,
) -> VecMonitor:
    """``num_envs`` copies of the team, every robot a row, as one SB3 ``VecEnv`` (monitored).

    ``.venv`` is the :class:`SeededSB3VecEnv` under SB3's ``VecMonitor``.

    Args:
        scenario: registered name or Scenario.
        num_envs: copies of the environment (each with ``scenario.n_robots`` rows).
        config: environment configuration.
    """
    if num_envs < 1:
        raise ValueError(f"num_envs must be at least 1, got {num_envs}")
    parallel = TargetTrackingEnv(scenario=scenario, config=config)
    vec = StepInfosVecEnv(parallel)
    concatenated = ss.concat_vec_envs_v1(vec, num_envs, num_cpus=0, base_class="gymnasium")
    return VecMonitor(SeededSB3VecEnv(concatenated))


class BatchedSB3VecEnv(VecEnv):
    """:class:`BatchedTargetTracking` as an SB3 ``VecEnv``: every robot of every world a row
    (parameter sharing), world-major, as SuperSuit orders them.

    Rows carry what :func:`make_sb3_vec_env` gives SB3: float32 rewards, ``dones`` per row, and
    for the rows of a world that ended, ``terminal_observation`` and ``TimeLimit.truncated``
    in its info dict; the other rows' info dicts are empty (the per-robot cost terms and
    contacts are in :attr:`last_infos`, as arrays). ``seed(s)`` then ``reset()`` seeds world
    ``i`` with ``s + i``, as SuperSuit's ``concat_vec_envs_v1`` does, so the two adapters give
    the same rows.
    """

    def __init__(
        self,
        scenario: str | Scenario = "paper_wall",
        num_envs: int = 1,
        config: EnvConfig | None = None,
    ) -> None:
        self.batched = BatchedTargetTracking(scenario, num_envs, config)
        self.n_worlds = num_envs
        rows = num_envs * self.batched.n_robots
        super().__init__(rows, self.batched.observation_space, self.batched.action_space)
        self.last_infos: dict[str, NDArray[Any]] = {}
        self._actions: NDArray[np.float64] | None = None
        self._next_seed: int | None = None

    def seed(self, seed: int | None = None) -> Sequence[int | None]:  # type: ignore[override]
        self._next_seed = seed
        return [None if seed is None else seed + i for i in range(self.n_worlds)]

    def reset(self) -> NDArray[np.float32]:
        seed, self._next_seed = self._next_seed, None
        observations, self.last_infos = self.batched.reset(seed=seed)
        self.reset_infos = [{} for _ in range(self.num_envs)]
        return observations.reshape(self.num_envs, -1)

    def step_async(self, actions: NDArray[np.floating]) -> None:
        self._actions = np.asarray(actions).reshape(self.n_worlds, self.batched.n_robots, 3)

    def step_wait(
        self,
    ) -> tuple[NDArray[np.float32], NDArray[np.float32], NDArray[np.bool_], list[dict[str, Any]]]:
        if self._actions is None:
            raise RuntimeError("step_async() must come before step_wait()")
        observations, rewards, terminations, truncations, infos = self.batched.step(self._actions)
        self._actions = None
        self.last_infos = infos
        dones = (terminations | truncations).reshape(-1)
        row_infos: list[dict[str, Any]] = [{} for _ in range(self.num_envs)]
        if "_final_obs" in infos:
            final = infos["final_obs"].reshape(self.num_envs, -1)
            timeout = infos["TimeLimit.truncated"].reshape(-1)
            for row in np.flatnonzero(dones).tolist():
                row_infos[row]["terminal_observation"] = final[row]
                if timeout[row]:
                    row_infos[row]["TimeLimit.truncated"] = True
        return (
            observations.reshape(self.num_envs, -1),
            rewards.reshape(-1).astype(np.float32),
            dones,
            row_infos,
        )

    def close(self) -> None:
        self.batched.close()

    def get_attr(self, attr_name: str, indices: Any = None) -> list[Any]:
        return [getattr(self.batched, attr_name, None) for _ in self._get_indices(indices)]

    def set_attr(self, attr_name: str, value: Any, indices: Any = None) -> None:
        raise AttributeError(f"BatchedSB3VecEnv rows share one world batch: cannot set {attr_name}")

    def env_method(
        self, method_name: str, *method_args: Any, indices: Any = None, **method_kwargs: Any
    ) -> list[Any]:
        raise AttributeError(f"BatchedSB3VecEnv rows are not separate envs: no {method_name}()")

    def env_is_wrapped(self, wrapper_class: type, indices: Any = None) -> list[bool]:
        return [False for _ in self._get_indices(indices)]


def make_batched_sb3_vec_env(
    scenario: str | Scenario = "paper_wall",
    num_envs: int = 1,
    config: EnvConfig | None = None,
) -> VecMonitor:
    """:class:`BatchedSB3VecEnv` under SB3's ``VecMonitor`` (episode return and length per
    row in ``info["episode"]``, and so in SB3's ``ep_info_buffer``)."""
    return VecMonitor(BatchedSB3VecEnv(scenario, num_envs, config))


def _zero_publications(
    shape: tuple[int, ...], n_robots: int, time_s: NDArray[np.float64]
) -> tuple[NDArray[Any], ...]:
    """Zeroed arrays in :class:`envs.rtdb.Publication`'s field order, with the leading ``shape``
    before the writer axis, after the given ``time_s`` array."""
    return (
        time_s,
        np.zeros((*shape, n_robots, 3)),
        np.zeros((*shape, n_robots, 3)),
        np.zeros((*shape, n_robots), dtype=bool),
        np.zeros((*shape, n_robots, 2)),
        np.zeros((*shape, n_robots, 2, 2)),
    )
