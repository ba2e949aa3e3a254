"""Run any policy on any scenario and measure it: the one harness every policy goes through.

:func:`evaluate` plays episodes with one controller per robot (each acting on its own
observation only), records what :mod:`train.metrics` needs and returns the evaluation JSON.
Episodes are independent jobs (:func:`play_episode`), run in this process or as Ray tasks
(:mod:`train.backends`); the JSON is the same either way except ``action_time_ms``, a
wall-clock measurement that differs from run to run on any backend.
"""

from __future__ import annotations

import dataclasses
import json
import time
import uuid
from collections.abc import Callable, Iterable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Annotated, Any

import numpy as np
import tyro

from baselines.registry import check_policy, is_policy_name, make_controllers
from controllers import Controller
from envs import COST_INFO_KEYS, EnvConfig, Scenario, get_scenario, target_tracking_v3
from envs.env import TargetTrackingEnv
from envs.files import check_output_file, write_text_atomic
from envs.validation import require_integers
from train.backends import (
    LOCAL,
    BackendOptions,
    ShippedPath,
    built_once,
    pack_path,
    release,
    run_jobs,
)
from train.metrics import (
    ConvergenceCriteria,
    EpisodeRecord,
    EpisodeSummary,
    aggregate,
    covariance_efficiency,
    summarise,
)

MAX_RECORDED_STEPS = 100_000
"""Longest episode the recorder takes (steps). It keeps every step (the metrics read hold windows
and the last seconds), about 1 KB per step for two robots (README, "What is refused"), so an
episode must be bounded in steps as well as in seconds (``Scenario.time_limit_s``)."""


@dataclass(frozen=True, kw_only=True)
class EpisodeOptions:
    """The options of every command that plays a policy's episodes and measures them
    (``evaluate``, ``benchmark``)."""

    trust_pickle: bool = False
    """Allow policies stored as pickles (SB3 ``.zip`` models, RLlib checkpoint directories),
    which run arbitrary code when loaded: only for files you trust. ``.pt`` checkpoints never
    need it."""
    progress: bool = True
    """Show progress bars."""
    env: EnvConfig = field(default_factory=EnvConfig)
    """Environment configuration (every field is an option, e.g. --env.rtdb.drop-probability)."""
    criteria: ConvergenceCriteria = field(default_factory=ConvergenceCriteria)
    backend: Annotated[BackendOptions, tyro.conf.arg(name="")] = field(
        default_factory=BackendOptions
    )
    """Where the episodes run (``--backend ray``: Ray tasks)."""


@dataclass(frozen=True, kw_only=True)
class EvaluateArgs(EpisodeOptions):
    """Evaluate a policy: ``python -m train evaluate --policy nmpfc --scenario paper_wall``."""

    policy: str = "nmpfc"
    """A policy name (nmpfc, apf, zero, random, or one another package registers) or the path
    of a trained policy file (.pt, .zip, an RLlib directory): :mod:`baselines.registry`."""
    scenario: str = "paper_wall"
    """A registered scenario name (see ``envs.list_scenarios()``)."""
    scenario_file: Path | None = None
    """A scenario JSON file; overrides ``scenario``."""
    n_robots: int | None = None
    """Team size, for scenarios that take one (team_of_n)."""
    start_jitter_m: float | None = None
    """Perturb robot starts by up to this distance at each reset (m); None keeps the scenario's."""
    time_limit_s: float | None = None
    """Episode length (s); None keeps the scenario's."""
    episodes: int = 10
    """Number of episodes; episode k is reset with seed ``seed + k``."""
    seed: int = 0
    json: Path | None = None
    """Write the metrics here as JSON."""
    video: Path | None = None
    """Write an MP4 of the first episode here (replayed in this process with rendering)."""
    stochastic: bool = False
    """Play actions drawn from the policy's action distribution (``predict(...,
    deterministic=False)``) instead of its mode; a learned policy's draws are seeded by each
    episode's seed, so the run still repeats bit for bit. The experts are deterministic."""

    def __post_init__(self) -> None:
        require_integers(self, ("episodes",), 1)
        require_integers(self, ("seed",), 0)
        if self.video is not None and self.video.suffix.lower() != ".mp4":
            raise ValueError(f"EvaluateArgs.video must end in .mp4, got {str(self.video)!r}")


def build_scenario(
    name: str,
    scenario_file: Path | None = None,
    n_robots: int | None = None,
    start_jitter_m: float | None = None,
    time_limit_s: float | None = None,
) -> Scenario:
    """The scenario named on a command line, with its common overrides."""
    if scenario_file is not None:
        scenario = Scenario.from_json(scenario_file)
        if n_robots is not None:
            raise ValueError("--n-robots cannot be combined with --scenario-file")
    else:
        overrides: dict[str, Any] = {} if n_robots is None else {"n_robots": n_robots}
        scenario = get_scenario(name, **overrides)
    if start_jitter_m is not None:
        scenario = dataclasses.replace(scenario, start_jitter_m=start_jitter_m)
    if time_limit_s is not None:
        scenario = dataclasses.replace(scenario, time_limit_s=time_limit_s)
    return scenario


def check_recordable(env: TargetTrackingEnv) -> None:
    """Raise ``ValueError`` naming the fields when ``env``'s episodes are too long to record."""
    if env.max_steps > MAX_RECORDED_STEPS:
        raise ValueError(
            f"Scenario.time_limit_s = {env.scenario.time_limit_s:g} s at EnvConfig."
            f"control_period_s = {env.config.control_period_s:g} s is {env.max_steps} steps; the "
            f"evaluation records every step and takes at most {MAX_RECORDED_STEPS}: shorten the "
            "episode or lengthen the control period"
        )


def run_episode(
    env: TargetTrackingEnv,
    controllers: dict[str, Controller],
    seed: int,
    on_step: Callable[[TargetTrackingEnv], None] | None = None,
    deterministic: bool = True,
) -> EpisodeRecord:
    """Play one episode from ``env.reset(seed=seed)`` and record it; ``deterministic`` is
    passed to every ``predict``.

    Raises:
        ValueError: an episode longer than :data:`MAX_RECORDED_STEPS`.
    """
    check_recordable(env)
    observations, _ = env.reset(seed=seed)
    for k, controller in enumerate(controllers.values()):
        controller.reset(seed + 7919 * k)
    record = EpisodeRecord(
        scenario=env.scenario.name, seed=seed, period_s=env.config.control_period_s
    )
    _record_step(record, env)
    if on_step is not None:
        on_step(env)
    while env.agents:
        actions = {}
        for agent, obs in observations.items():
            start = time.perf_counter()
            actions[agent], _ = controllers[agent].predict(obs, deterministic=deterministic)
            record.action_time_s.append(time.perf_counter() - start)
        observations, *_ = env.step(actions)
        record.actions.append(
            np.clip([actions.get(a, np.zeros(3)) for a in env.possible_agents], -1.0, 1.0)
        )
        _record_step(record, env)
        if on_step is not None:
            on_step(env)
    return record


def _record_step(record: EpisodeRecord, env: TargetTrackingEnv) -> None:
    scene = env.snapshot()
    robot_xy = scene["robot_pose"][:, 0:2]
    delta = robot_xy - scene["target_xy"]
    distance = np.hypot(delta[:, 0], delta[:, 1])
    bearing = np.arctan2(delta[:, 1], delta[:, 0])
    record.robot_xy.append(robot_xy)
    record.target_xy.append(scene["target_xy"])
    record.distance_m.append(distance)
    record.bearing_rad.append(bearing)
    record.cov_efficiency.append(covariance_efficiency(distance, bearing, env.config.sensor.noise))
    record.contacts.append(scene["contacts"])
    record.visible.append(scene["visible"])
    radius = env.scenario.robot_radius_m
    gaps = np.hypot(*(robot_xy[:, None] - robot_xy[None]).transpose(2, 0, 1)) - 2 * radius
    gaps[np.diag_indices(len(robot_xy))] = np.inf
    record.mate_clearance_m.append(float(gaps.min()))
    record.obstacle_clearance_m.append(float(env.capsule_clearance.min()))
    # env.last_infos holds every robot's infos, also for robots that are already done.
    all_infos = env.last_infos
    record.merged_covariance_det.append(all_infos[env.possible_agents[0]]["merged_covariance_det"])
    record.cost_terms.append(
        np.array([[all_infos[a][key] for key in COST_INFO_KEYS] for a in env.possible_agents])
    )


ControllerFactory = Callable[[TargetTrackingEnv], dict[str, Controller]]


@dataclass(frozen=True)
class SharedPolicy:
    """A :data:`ControllerFactory`: one policy shared by every robot."""

    policy: Controller

    def __call__(self, env: TargetTrackingEnv) -> dict[str, Controller]:
        return dict.fromkeys(env.possible_agents, self.policy)


@dataclass(frozen=True, eq=False)
class PolicySource:
    """A policy as any process can rebuild it.

    ``spec`` is a built-in name or a policy path, as :func:`make_controllers` takes it;
    ``payload`` is the packed content of that path (:func:`train.backends.pack_path`), for
    processes that may not see the path; ``factory``, if given, builds the controllers instead.
    """

    spec: str
    payload: bytes | None = None
    factory: ControllerFactory | None = None
    trust_pickle: bool = False
    """Load ``spec`` even if it is a pickled format (:func:`check_policy`)."""

    @classmethod
    def of(
        cls, spec: str, backend: BackendOptions = LOCAL, trust_pickle: bool = False
    ) -> PolicySource:
        """``spec``, with its file's content when ``backend`` runs episodes elsewhere."""
        check_policy(spec, trust_pickle)
        if is_policy_name(spec) or backend.is_local:
            return cls(spec, trust_pickle=trust_pickle)
        return cls(spec, payload=pack_path(Path(spec)), trust_pickle=trust_pickle)


@dataclass(frozen=True, eq=False)
class EpisodeSetup:
    """What every episode of one evaluation shares; jobs are reset seeds (:func:`play_episode`)."""

    scenario: Scenario
    env_config: EnvConfig
    policy: PolicySource
    criteria: ConvergenceCriteria
    deterministic: bool = True
    """Play the mode of each policy's action distribution (else draws from it)."""
    token: str = field(default_factory=lambda: uuid.uuid4().hex)
    """Identifies the setup in the processes that build it once for all its episodes."""


def _environment_and_controllers(
    setup: EpisodeSetup,
) -> tuple[TargetTrackingEnv, dict[str, Controller], ShippedPath | None]:
    """Build the setup's environment and controllers (the shipped policy kept with them)."""
    env = target_tracking_v3.parallel_env(scenario=setup.scenario, config=setup.env_config)
    source = setup.policy
    shipped = None if source.payload is None else ShippedPath(source.payload)
    if source.factory is not None:
        controllers = source.factory(env)
    else:
        controllers = make_controllers(
            source.spec if shipped is None else str(shipped.path), env, source.trust_pickle
        )
    return env, controllers, shipped


def play_episode(setup: EpisodeSetup, seed: int) -> tuple[EpisodeSummary, list[float]]:
    """One evaluation episode, reset with ``seed``: its summary and action times (s).

    The environment and controllers are built once per setup and process, and reset for
    every episode (:func:`run_episode`).
    """
    env, controllers, _ = built_once(setup.token, lambda: _environment_and_controllers(setup))
    record = run_episode(env, controllers, seed, deterministic=setup.deterministic)
    desired_distance_m = env.config.reward.cost.desired_distance_m
    return summarise(record, desired_distance_m, setup.criteria), record.action_time_s


def play_episodes(
    setup: EpisodeSetup,
    seeds: Iterable[int],
    backend: BackendOptions = LOCAL,
    progress: str | None = None,
) -> dict[str, Any]:
    """Play one episode per seed and return the aggregated metrics (:func:`aggregate`).

    Args:
        setup: scenario, environment configuration, policy and convergence test.
        seeds: reset seed of each episode.
        backend: where the episodes run.
        progress: a progress bar with this description (None: no bar).
    """
    try:
        results = run_jobs(play_episode, setup, list(seeds), backend, progress)
    finally:
        # Nothing of this setup is kept in this process past its evaluation.
        release(setup.token)
    summaries = [summary for summary, _ in results]
    action_times = [t for _, times in results for t in times]
    return aggregate(summaries, action_times)


def evaluate(args: EvaluateArgs, policy: PolicySource | None = None) -> dict[str, Any]:
    """Evaluate ``args.policy`` and return (and optionally write) the metrics JSON.

    Args:
        args: what to evaluate and where.
        policy: the policy to play instead of ``args.policy`` (e.g. variants of a policy, as
            the ablation plays); ``args.policy`` then only names the result.
    """
    if args.json is not None:
        check_output_file(args.json, "--json")
    scenario = build_scenario(
        args.scenario, args.scenario_file, args.n_robots, args.start_jitter_m, args.time_limit_s
    )
    # The env's own checks of the scenario against the config, before any episode starts.
    env = target_tracking_v3.parallel_env(scenario=scenario, config=args.env)
    check_recordable(env)
    env.close()
    source = (
        PolicySource.of(args.policy, args.backend, trust_pickle=args.trust_pickle)
        if policy is None
        else policy
    )
    setup = EpisodeSetup(
        scenario=scenario,
        env_config=args.env,
        policy=source,
        criteria=args.criteria,
        deterministic=not args.stochastic,
    )
    seeds = range(args.seed, args.seed + args.episodes)
    progress = f"{args.policy} on {scenario.name}" if args.progress else None
    result = {
        "policy": args.policy,
        "scenario": scenario.name,
        "stochastic": args.stochastic,
        "start_jitter_m": scenario.start_jitter_m,
        **play_episodes(setup, seeds, args.backend, progress),
    }
    if args.video is not None:
        result["video"] = str(args.video)
        result["video_frames"] = write_video(setup, args.seed, args.video)
    if args.json is not None:
        write_text_atomic(args.json, json.dumps(result, indent=2) + "\n")
    return result


def write_video(setup: EpisodeSetup, seed: int, path: Path) -> int:
    """Play the episode of ``seed`` with rendering and write it to ``path`` as MP4; frame count.

    The episode is the one :func:`play_episode` plays for ``seed`` (rendering draws no random
    numbers, and the controllers are reset with the same seeds).
    """
    import imageio.v2 as imageio

    env = target_tracking_v3.parallel_env(
        scenario=setup.scenario, render_mode="rgb_array", config=setup.env_config
    )
    source = setup.policy
    controllers = (
        source.factory(env) if source.factory is not None else make_controllers(source.spec, env)
    )
    frames: list[Any] = []
    run_episode(
        env,
        controllers,
        seed,
        on_step=lambda e: frames.append(e.render()),
        deterministic=setup.deterministic,
    )
    env.close()
    path.parent.mkdir(parents=True, exist_ok=True)
    fps = round(1.0 / setup.env_config.control_period_s)
    # macro_block_size=1: keep the renderer's frame size instead of rounding it up to 16.
    imageio.mimsave(path, frames, fps=fps, macro_block_size=1)  # type: ignore[arg-type]
    return len(frames)
