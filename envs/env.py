"""Multi-robot active target tracking with obstacle avoidance, as a PettingZoo ParallelEnv.

## Description
A team of 3-wheel omnidirectional robots must keep a ball (the target) at a set distance and at
well-spread bearings while avoiding each other, the ball and obstacles, even when walls hide the
ball from some of them. Physics is pymunk (:mod:`envs.physics`); each robot perceives the ball
with an omnidirectional camera that walls and other robots occlude (:mod:`envs.sensing`), shares
its pose and observations through a real-time database with latency and drops (:mod:`envs.rtdb`)
and fuses everything it receives in its own Kalman filter (:mod:`envs.cte`). The source is
Nascimento et al., *Multi-Robot Systems Formation Control with Obstacle Avoidance*, IFAC 2014.

## Action Space
``Box(-1, 1, (3,), float32)`` per robot: the normalised robot-frame command ``[v, vn, w]``,
mapped linearly onto ``[control_lower, control_upper]`` of ``EnvConfig.robot.model`` (default
+-1.5 m/s, +-1.5 m/s, +-3 rad/s), then scaled down by wheel-speed saturation (direction kept) and
passed through the first-order lag of the wheel controllers. Out-of-range values are clipped;
NaN or infinite values, and values that are not real numbers (complex, string, bool dtypes),
raise ``ValueError`` naming the agent. Each agent has its own space object, seeded by
``reset(seed)`` with ``seed + i`` for agent i.

## Observation Space
A flat ``float32`` Box per robot; the layout is :class:`envs.layout.ObservationLayout`
(``env.layout``; ``env.layout.unpack(obs)`` gives named fields). Positions are relative to the
robot, in the world frame. With the default ``max_team_size=8`` and ``max_obstacles_observed=8``
the size is 140:

====================  =====  ==================================================================
field                 size   content
====================  =====  ==================================================================
self_position         2      own x, y (m)
self_heading          2      cos, sin of own heading
self_velocity         3      own vx, vy (m/s), omega (rad/s)
last_action           3      last applied normalised action
mate_mask             7      teammate slot in use (known through the RTDB)
mate_position         14     teammate position relative to own (m)
mate_velocity         14     teammate velocity (m/s)
mate_heading          14     teammate cos, sin of heading
mate_age              7      age of the teammate's RTDB entry (s)
target_known          1      the CTE has a track of the target
target_position       2      CTE target position relative to own (m)
target_velocity       2      CTE target velocity (m/s)
target_covariance     3      CTE position covariance var_x, cov_xy, var_y (m^2)
target_visible        1      own camera sees the target now
target_unseen_time    1      time since any observation was fused (s)
obstacle_mask         8      obstacle slot in use
obstacle_capsule      40     nearest capsules: a, b relative to own (m), radius (m)
obstacle_velocity     16     capsule velocity (m/s)
====================  =====  ==================================================================

## Rewards
Per robot, ``-(stage cost of eq. (1)) / cost_scale - contact_penalty * contacts``, the stage
cost being the weighted terms C, D, Or, P, M, Ob, CE of :mod:`envs.cost` evaluated at the
true current state (with the protection-zone weights). ``infos[agent]["cost_C"]`` to
``["cost_CE"]`` give the weighted terms.

## Starting State
The scenario's robot starts, each moved by up to ``Scenario.start_jitter_m`` (uniform in a disc,
redrawn until valid) and, for scenarios with ``random_obstacles``, discs drawn from the reset
seed. The RTDB starts filled with the first publication, so a robot whose view is blocked knows
the target from its mates at t = 0.

## Episode End
Truncation when the scenario's ``time_limit_s`` is reached (default 30 s, 750 steps); with
``RewardConfig.terminate_on_contact`` a robot is terminated at its first contact.

## Arguments
``parallel_env(scenario="paper_wall", render_mode=None, config=EnvConfig(), max_cycles=None,
n_robots=None)``: ``scenario`` is a registered name (:func:`envs.list_scenarios`), a scenario
JSON path, a dict (:meth:`envs.Scenario.to_dict`) or an :class:`envs.Scenario`; ``render_mode``
is ``None``, ``"rgb_array"`` or ``"human"``; ``config`` an :class:`envs.EnvConfig`;
``max_cycles`` (PettingZoo's keyword) the steps before truncation, replacing the scenario's
``time_limit_s``; ``n_robots`` the team size, for scenarios whose builder takes one
(``team_of_n``). A config whose physics substep is too long for the scenario's
speeds and thinnest obstacle is refused (:func:`envs.physics.substep_problem`).
``reset(seed, options)``: ``seed`` a non-negative integer or None; the env takes no options (a
non-dict is refused, unknown keys warn).

## Infos
Flat: every key below is present for every live agent at reset and on every step, with a fixed
type, so that tensor-based libraries (TorchRL's ``PettingZooWrapper``) can build their specs from
the first infos. The keys are :data:`INFO_KEYS`:

=========================  =====  ==============================================================
key                        type   content
=========================  =====  ==============================================================
cost_C                     float  weighted covariance term C
cost_D                     float  weighted distance term D
cost_Or                    float  weighted orientation term Or
cost_P                     float  weighted position (angle to the ball's velocity) term P
cost_M                     float  weighted mates term M
cost_Ob                    float  weighted obstacles term Ob
cost_CE                    float  weighted control-effort term CE
                                  (the seven sum to the stage cost of Rewards above)
contacts_robot_obstacle    int    this robot's contacts with obstacles this step
contacts_robot_robot       int    this robot's contacts with teammates this step
contacts_robot_target      int    this robot's contacts with the ball this step
distance_to_target_m       float  true distance from the robot centre to the ball (m)
merged_covariance_det      float  det of the information-form fusion of all robots' predicted
                                  observation covariances at the true positions (m^4): what the
                                  C term minimises
target_visible             bool   the robot's camera sees the ball now
time_s                     float  simulated time since reset (s)
TimeLimit.truncated        bool   True on the step the time limit ends a robot's episode without
                                  a termination (SB3's convention: bootstrap, not terminal)
=========================  =====  ==============================================================

## State
``state()`` and ``state_space``: PettingZoo's global state, the true world (robot poses and
velocities, ball, every obstacle capsule, the clock) as a flat float32 vector of
``state_layout.size`` entries (:mod:`envs.state`, 334 with the default ``max_team_size=8`` and
``max_obstacles_in_state=32``), for centralised critics. Policies that run on a robot must not
read it.

## Version History
* v3: ``CTEConfig.reacquire_after_s`` is 0.3 s by default (it was inf): a robot's CTE track
  that has fused nothing for that long while its gate rejects every measurement (the ball
  turned or bounced beyond the gate) restarts from the rejected measurements, as a new track,
  instead of drifting on its old velocity with the ball in plain sight. The estimates, and so
  the observations, differ from v2's only in episodes where a track is lost and re-acquired;
  physics, rewards and the spaces are unchanged. v2 stays as :mod:`envs.target_tracking_v2`
  (``TargetTracking-v2``), which forces ``reacquire_after_s=inf``.
* v2: each robot's CTE inverts and multiplies its 2x2 and 4x4 matrices in closed form
  (Gauss-Jordan elimination and plain loops, ``CTEConfig.linear_algebra="closed_form"``) instead
  of calling LAPACK and BLAS. The estimates, and so the observations, differ from v1's by about
  1e-15 relative, which closed-loop trajectories can grow over an episode; the batched env runs
  about 1.9x faster on open_field. Physics, rewards, infos and the spaces are unchanged. v1 stays
  as :mod:`envs.target_tracking_v1` (``TargetTracking-v1``), which forces ``"lapack"``.
* v1: infos flattened to fixed keys present on every step (``cost_terms`` and ``contacts``
  dicts became ``cost_<term>`` and ``contacts_<kind>``; ``TimeLimit.truncated`` is on every
  step, False until the time limit), ``state()`` and ``state_space``; ``max_cycles`` and
  ``n_robots`` arguments. Observations, rewards and dynamics are unchanged from v0.
* v0: initial version.
* v0 (unchanged for accepted input): configs whose substep lets bodies tunnel, unsound
  scenarios, negative seeds and non-real actions are refused with errors naming the field;
  the spaces are per agent and seeded by ``reset``.
"""

from __future__ import annotations

import warnings
from typing import Any

import numpy as np
from gymnasium import spaces
from gymnasium.utils import seeding
from numpy.typing import NDArray
from pettingzoo import ParallelEnv

from envs.config import EnvConfig
from envs.cost import TERM_KEYS, compile_cost, team_weighted_terms
from envs.cte import CooperativeTargetEstimator, TeamMeasurements
from envs.info_keys import CONTACT_INFO_KEYS, COST_INFO_KEYS
from envs.layout import ObservationLayout, field_offsets, fill_observations
from envs.physics import World, WorldBatch, substep_problem
from envs.rtdb import RTDB, Publication
from envs.scenario import Disc, Scenario, Wall
from envs.scenarios import ScenarioSpec, resolve_scenario
from envs.sensing import camera_readings
from envs.state import StateLayout


class TargetTrackingEnv(ParallelEnv):
    """See the module docstring."""

    metadata: dict[str, Any] = {
        "name": "target_tracking_v3",
        "render_modes": ["human", "rgb_array"],
        "render_fps": 25,
        "is_parallelizable": True,
    }

    def __init__(
        self,
        scenario: ScenarioSpec = "paper_wall",
        render_mode: str | None = None,
        config: EnvConfig | None = None,
        max_cycles: int | None = None,
        n_robots: int | None = None,
    ) -> None:
        config = EnvConfig() if config is None else config
        if not isinstance(config, EnvConfig):
            raise ValueError(f"config must be an EnvConfig, got {type(config).__name__}")
        overrides: dict[str, Any] = {}
        if n_robots is not None:
            overrides["n_robots"] = n_robots
        if max_cycles is not None:
            if type(max_cycles) is not int or max_cycles < 1:
                raise ValueError(f"max_cycles must be an integer of at least 1, got {max_cycles!r}")
            overrides["time_limit_s"] = max_cycles * config.control_period_s
        scenario = resolve_scenario(scenario, **overrides)
        if scenario.n_robots > config.max_team_size:
            raise ValueError(
                f"scenario {scenario.name!r} has {scenario.n_robots} robots but "
                f"EnvConfig.max_team_size is {config.max_team_size}"
            )
        problem = substep_problem(scenario, config)
        if problem is not None:
            raise ValueError(problem)
        if render_mode is not None and render_mode not in self.metadata["render_modes"]:
            raise ValueError(
                f"render_mode must be None or one of {self.metadata['render_modes']}, "
                f"got {render_mode!r}"
            )
        self.scenario = scenario
        self.config = config
        self.render_mode = render_mode
        self.layout = ObservationLayout(config.max_team_size, config.max_obstacles_observed)
        self._field_offsets = field_offsets(self.layout)
        n_capsules = scenario.capsule_count()
        if n_capsules > config.max_obstacles_in_state:
            raise ValueError(
                f"scenario {scenario.name!r} has {n_capsules} obstacle capsules but "
                f"EnvConfig.max_obstacles_in_state is {config.max_obstacles_in_state}"
            )
        self.state_layout = StateLayout(config.max_team_size, config.max_obstacles_in_state)
        self.state_space = spaces.Box(-np.inf, np.inf, (self.state_layout.size,), np.float32)
        self.model = config.robot.model
        self.n_robots = scenario.n_robots
        self.possible_agents = [f"robot_{i}" for i in range(self.n_robots)]
        self.agents: list[str] = []
        self.max_steps = int(round(scenario.time_limit_s / config.control_period_s))
        # One space object per agent, so that each is seeded with its own stream at reset.
        self._observation_spaces = {
            agent: spaces.Box(-np.inf, np.inf, (self.layout.size,), np.float32)
            for agent in self.possible_agents
        }
        self._action_spaces = {
            agent: spaces.Box(-1.0, 1.0, (3,), np.float32) for agent in self.possible_agents
        }
        n = self.n_robots
        # Mate slots of each observer: the other robots in index order.
        self._mate_index = np.array(
            [[j for j in range(n) if j != i] for i in range(n)], dtype=np.intp
        ).reshape(n, n - 1)
        cost, noise = config.reward.cost, config.sensor.noise
        self._cost_constants = compile_cost(cost, noise)
        self._noise_coefficients = noise.coefficients
        self._single_robot_determinant = noise.single_robot_determinant(cost.desired_distance_m)
        self._renderer: Any = None
        self.np_random, self.np_random_seed = seeding.np_random(None)
        self.world: World | None = None
        # The single env's world is a batch of one: the same compiled stepping as
        # envs.vector.BatchedTargetTracking's.
        self._physics = WorldBatch(scenario, config, 1)
        self._this_world = np.ones(1, dtype=bool)
        motion = scenario.target_motion
        self._walk_std = motion.accel_std_mps2 * config.control_period_s
        self._walk_noise = np.zeros((1, 2))

    # -- PettingZoo API ----------------------------------------------------------------------

    def observation_space(self, agent: str) -> spaces.Box:
        self._check_agent_name(agent)
        return self._observation_spaces[agent]

    def action_space(self, agent: str) -> spaces.Box:
        self._check_agent_name(agent)
        return self._action_spaces[agent]

    def reset(
        self, seed: int | None = None, options: dict[str, Any] | None = None
    ) -> tuple[dict[str, NDArray[np.float32]], dict[str, dict[str, Any]]]:
        if seed is not None and (
            isinstance(seed, bool) or not isinstance(seed, int | np.integer) or seed < 0
        ):
            raise ValueError(f"reset seed must be a non-negative integer or None, got {seed!r}")
        if options is not None:
            if not isinstance(options, dict):
                raise ValueError(f"reset options must be a dict or None, got {options!r}")
            if options:
                # PettingZoo's own API tests pass made-up options, so they cannot be refused.
                warnings.warn(
                    f"reset options {sorted(map(str, options))} are ignored: this env takes no "
                    "reset options (the start state comes from the scenario and the seed)",
                    stacklevel=2,
                )
        if seed is not None or self.world is None:
            self.np_random, self.np_random_seed = seeding.np_random(
                None if seed is None else int(seed)
            )
        if seed is not None:
            # As PettingZoo's seed test does: agent i's spaces sample from seed + i. Their
            # generators are their own, so the episode's draws do not depend on sampling.
            for i, agent in enumerate(self.possible_agents):
                self._action_spaces[agent].seed(int(seed) + i)
                self._observation_spaces[agent].seed(int(seed) + i)
        rng = self.np_random
        robot_xy, robot_theta, discs = draw_start(self.scenario, rng)
        self.random_discs = discs
        self.world = World(self.scenario, self.config, robot_xy, robot_theta, discs, rng)
        self._physics.install(0, self.world)
        self.rtdb = RTDB(self.config.rtdb, rng)
        self.cte = CooperativeTargetEstimator(
            self.n_robots, self.config.cte, self.config.control_period_s
        )
        self.agents = list(self.possible_agents)
        self._alive = np.ones(self.n_robots, dtype=bool)
        self.step_count = 0
        self.last_action = np.zeros((self.n_robots, 3))
        self.previous_command = np.zeros((self.n_robots, 3))
        self.episode_contacts = np.zeros((self.n_robots, 3), dtype=np.int64)
        # A step ends with the cameras' line of sight; a reset does it here.
        self._physics.see(self._alive[None], self._this_world)
        publication = self._sense()
        self.rtdb.reset(publication)
        self._fuse(publication, first=True)
        terms = self._weighted_terms(np.zeros((self.n_robots, 3)))
        observations = self._observations()
        infos = self._infos(terms.tolist(), self.world.contacts.tolist())
        self.last_infos = infos
        return observations, infos

    def step(
        self, actions: dict[str, Any]
    ) -> tuple[
        dict[str, NDArray[np.float32]],
        dict[str, float],
        dict[str, bool],
        dict[str, bool],
        dict[str, dict[str, Any]],
    ]:
        if self.world is None:
            raise RuntimeError("call reset() before step()")
        if not self.agents:
            raise RuntimeError("the episode is over: every agent is done; call reset()")
        # Rows of robots that are done are zero: their action and their command.
        self.last_action = self._validate_actions(actions)
        if self.scenario.target_motion.kind == "random_walk":
            self._walk_noise[0] = self.np_random.normal(0.0, self._walk_std, size=2)
        self._physics.step(
            self.last_action[None], self._alive[None], self._walk_noise, self._this_world
        )
        self.step_count += 1
        publication = self._sense()
        self.rtdb.publish_and_deliver(publication)
        self._fuse(publication, first=False)

        physics = self._physics
        terms = self._weighted_terms(physics.command[0])
        self.previous_command = physics.command[0].copy()
        contacts = physics.contacts[0]
        self.episode_contacts += contacts
        term_rows = terms.tolist()
        contact_rows = contacts.tolist()
        observations = self._observations()
        infos = self._infos(term_rows, contact_rows)
        self.last_infos = infos
        reward_config = self.config.reward
        truncated = self.step_count >= self.max_steps
        obs_out: dict[str, NDArray[np.float32]] = {}
        rewards: dict[str, float] = {}
        terminations: dict[str, bool] = {}
        truncations: dict[str, bool] = {}
        infos_out: dict[str, dict[str, Any]] = {}
        for i, (agent, alive) in enumerate(
            zip(self.possible_agents, self._alive.tolist(), strict=True)
        ):
            if not alive:
                continue
            row = term_rows[i]
            # Summed left to right, as numpy sums a row of seven.
            cost = row[0]
            for value in row[1:]:
                cost += value
            total_contacts = sum(contact_rows[i])
            terminated = bool(reward_config.terminate_on_contact) and total_contacts > 0
            obs_out[agent] = observations[agent]
            rewards[agent] = (
                -cost / reward_config.cost_scale - reward_config.contact_penalty * total_contacts
            )
            terminations[agent] = terminated
            truncations[agent] = truncated
            infos_out[agent] = infos[agent]
            # SB3's convention, so a timeout is bootstrapped rather than taken as terminal.
            infos[agent]["TimeLimit.truncated"] = truncated and not terminated
            if terminated or truncated:
                self._alive[i] = False
        if truncated or any(terminations.values()):
            self.agents = [
                a for a, alive in zip(self.possible_agents, self._alive, strict=True) if alive
            ]
        if self.render_mode == "human":
            self.render()
        return obs_out, rewards, terminations, truncations, infos_out

    def render(self) -> NDArray[np.uint8] | None:
        if self.render_mode is None:
            raise ValueError(
                "render() needs a render_mode: create the env with render_mode='rgb_array' "
                "or 'human'"
            )
        if self.world is None:
            raise RuntimeError("call reset() before render()")
        from envs.rendering import Renderer

        if self._renderer is None:
            self._renderer = Renderer(self.scenario, self.config, self.render_mode)
        return self._renderer.render(self.snapshot())

    def close(self) -> None:
        if self._renderer is not None:
            self._renderer.close()
            self._renderer = None

    def state(self) -> NDArray[np.float32]:
        """The true world state, ``(state_layout.size,)`` float32 (:mod:`envs.state`).

        For centralised critics and logging: it holds what no robot observes.
        """
        if self.world is None:
            raise RuntimeError("call reset() before state()")
        time_left_s = (self.max_steps - self.step_count) * self.config.control_period_s
        return self.state_layout.build_batch(
            self._physics, self._alive[None], np.array([time_left_s])
        )[0]

    # -- helpers used by renderers, controllers and evaluation --------------------------------

    def snapshot(self) -> dict[str, Any]:
        """Plain arrays describing the current scene (for rendering and logging)."""
        assert self.world is not None
        return {
            "time_s": self.world.time_s,
            "robot_pose": self.world.robot_pose.copy(),
            "target_xy": self.world.target_xy.copy(),
            "capsules": self.world.capsules.copy(),
            "polygons": [o.vertices for o in self.scenario.obstacles if hasattr(o, "vertices")],
            "visible": self.visible.copy(),
            "estimate_known": self.cte.known.copy(),
            "estimate_xy": self.cte.state[:, 0:2].copy(),
            "estimate_covariance": self.cte.covariance[:, 0:2, 0:2].copy(),
            "contacts": self.world.contacts.copy(),
        }

    @property
    def capsule_clearance(self) -> NDArray[np.float64]:
        """``(N, K)`` clearance from each robot's surface to every obstacle capsule now (m)."""
        return self._capsule_clearance

    # -- internals ---------------------------------------------------------------------------

    def _check_agent_name(self, agent: str) -> None:
        if agent not in self.possible_agents:
            raise ValueError(f"unknown agent {agent!r}; agents are {self.possible_agents}")

    def _validate_actions(self, actions: dict[str, Any]) -> NDArray[np.float64]:
        if not isinstance(actions, dict):
            raise ValueError(f"actions must be a dict keyed by agent, got {type(actions).__name__}")
        for agent in actions:
            if agent not in self.agents:
                raise ValueError(
                    f"action for {agent!r}, which is not a live agent; live agents: {self.agents}"
                )
        missing = [a for a in self.agents if a not in actions]
        if missing:
            raise ValueError(f"missing action for agent {missing[0]!r}")
        out = np.zeros((self.n_robots, 3))
        for i, (agent, alive) in enumerate(
            zip(self.possible_agents, self._alive.tolist(), strict=True)
        ):
            if not alive:
                continue
            action = actions[agent]
            # The common case, a real array of the right shape, skips the checks below.
            if type(action) is np.ndarray and action.shape == (3,) and action.dtype.kind in "fiu":
                out[i] = action
                continue
            try:
                array = np.asarray(action)
            except (TypeError, ValueError):
                raise ValueError(f"action for {agent!r} is not numeric: {action!r}") from None
            # Refused by kind rather than cast: numpy would parse strings, drop imaginary parts
            # and turn bools into 0 and 1 without a word.
            if array.dtype.kind not in "fiu":
                raise ValueError(
                    f"action for {agent!r} must be real numbers (float or int), got dtype "
                    f"{array.dtype}: {action!r}"
                )
            if array.shape != (3,):
                raise ValueError(f"action for {agent!r} must have shape (3,), got {array.shape}")
            out[i] = array
        if not np.isfinite(out).all():
            agent = self.possible_agents[int(np.argmin(np.isfinite(out).all(axis=1)))]
            raise ValueError(f"action for {agent!r} has NaN or infinite entries: {actions[agent]}")
        # np.clip on finite entries, without its Python wrapper.
        np.maximum(out, -1.0, out=out)
        np.minimum(out, 1.0, out=out)
        return out

    def _sense(self) -> Publication:
        """Camera observations of this period and the RTDB publication that carries them."""
        physics = self._physics
        n = self.n_robots
        # Drawn whoever sees the target, so the random stream does not depend on it.
        draws = self.np_random.standard_normal((n, 2))
        distance = np.empty(n)
        observation = np.empty((n, 2))
        covariance = np.empty((n, 2, 2))
        camera_readings(
            physics.robot_pose[0],
            physics.target_xy[0],
            draws,
            self._noise_coefficients,
            self.config.sensor.noise_enabled,
            distance,
            observation,
            covariance,
        )
        self.visible = self._physics.visible[0].copy()
        return Publication(
            time_s=float(physics.time_s[0]),
            pose=physics.robot_pose[0].copy(),
            velocity=physics.robot_velocity[0].copy(),
            observed=self.visible.copy(),
            observation=observation,
            covariance=covariance,
        )

    def _fuse(self, own: Publication, first: bool) -> None:
        """Fuse own and freshly received observations into every robot's CTE (after predicting
        every track one period, except at reset)."""
        rtdb = self.rtdb
        self.cte.fuse_team(
            not first,
            TeamMeasurements(
                own.observed,
                own.observation,
                own.covariance,
                own.time_s,
                rtdb.observed if first else rtdb.fresh,
                rtdb.observation,
                rtdb.covariance,
                rtdb.time_s,
            ),
        )

    def _weighted_terms(self, command: NDArray[np.float64]) -> NDArray[np.float64]:
        """Weighted stage-cost terms ``(N, 7)`` of every robot at the true state.

        Also stores the clearances to every capsule (reused by the observation), the distances to
        the target and the merged covariance determinant (reported in the infos).
        """
        physics = self._physics
        terms = np.empty((self.n_robots, len(TERM_KEYS)))
        self._capsule_clearance = np.empty((self.n_robots, len(physics.capsules[0])))
        self._target_distance = np.empty(self.n_robots)
        team_c = team_weighted_terms(
            physics.robot_pose[0],
            physics.target_xy[0],
            physics.target_velocity[0],
            physics.capsules[0],
            command,
            self.previous_command,
            self.scenario.robot_radius_m,
            self._cost_constants,
            terms,
            self._capsule_clearance,
            self._target_distance,
        )
        self._merged_covariance_det = float(team_c * self._single_robot_determinant)
        return terms

    def _observations(self) -> dict[str, NDArray[np.float32]]:
        physics = self._physics
        obs = np.zeros((self.n_robots, self.layout.size), dtype=np.float32)
        fill_observations(
            obs,
            self._field_offsets,
            physics.robot_pose[0],
            physics.robot_velocity[0],
            self.last_action,
            self._mate_index,
            self.rtdb.pose,
            self.rtdb.velocity,
            self.rtdb.time_s,
            float(physics.time_s[0]),
            self.cte.known,
            self.cte.state,
            self.cte.covariance,
            self.visible,
            self.cte.unseen_time_s,
            self.config.max_time_since_seen_s,
            physics.capsules[0],
            physics.capsule_velocity[0],
            self._capsule_clearance,
        )
        return dict(zip(self.possible_agents, obs, strict=True))

    def _infos(
        self, term_rows: list[list[float]], contact_rows: list[list[int]]
    ) -> dict[str, dict[str, Any]]:
        physics = self._physics
        distance = self._target_distance.tolist()
        merged_det = self._merged_covariance_det
        time_s = float(physics.time_s[0])
        return {
            agent: {
                **dict(zip(COST_INFO_KEYS, terms, strict=True)),
                **dict(zip(CONTACT_INFO_KEYS, contacts, strict=True)),
                "distance_to_target_m": distance_m,
                "merged_covariance_det": merged_det,
                "target_visible": visible,
                "time_s": time_s,
                "TimeLimit.truncated": False,
            }
            for agent, terms, contacts, distance_m, visible in zip(
                self.possible_agents,
                term_rows,
                contact_rows,
                distance,
                self.visible.tolist(),
                strict=True,
            )
        }


def draw_start(
    scenario: Scenario, rng: np.random.Generator
) -> tuple[NDArray[np.float64], NDArray[np.float64], tuple[Disc | Wall, ...]]:
    """:meth:`Scenario.draw_start`, under the name :mod:`envs.vector` imports."""
    return scenario.draw_start(rng)
