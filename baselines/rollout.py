"""Expert-labelled rollouts: several environments in lockstep, one batched NMPFC solve per step.

:func:`roll_out` plays episodes and labels every live robot's observation with the NMPFC action
for it. The expert is the NMPFC as it runs (:meth:`controllers.NMPFC.predict`): each robot's
stream of observations keeps its own warm start, the previous solution shifted by one period,
so a label is what that robot's NMPFC would command after planning along the same trajectory.
(Measured: cold-started solves, a pure function of the observation, make a weaker expert:
with 0.3 m start jitter, 12 of 12 open_field episodes succeeded warm, 7 of 12 cold; 8 of 12
paper_wall episodes either way.)

With a ``student`` and ``beta < 1`` the executed action is the expert's with probability
``beta`` and the student's otherwise, drawn per step per robot (DAgger's mixture policy); the
label is always the expert's. Each episode draws from its own stream, seeded by the mixing seed
and the episode's reset seed, so an episode's rows do not depend on which other episodes share
its batch: the episodes can be split over processes or machines (:mod:`train.backends`) and
give the same rows.
"""

from __future__ import annotations

from collections.abc import Iterator, Sequence
from typing import Any

import numpy as np
from numpy.typing import NDArray
from tqdm import tqdm

from baselines.dataset import Demonstrations
from controllers import NMPFC, Controller
from envs import COST_INFO_KEYS, TERM_KEYS, EnvConfig, Scenario, target_tracking_v3
from envs.env import TargetTrackingEnv
from envs.physics import compiled_chipmunk_supported
from envs.vector import BatchedTargetTracking


class ExpertLabeller:
    """The NMPFC over many robots' observation streams at once, one state per stream.

    Row for row this is :meth:`controllers.NMPFC.predict` of one NMPFC instance per stream:
    it keeps one :class:`~controllers.nmpfc.controller.NMPFCState` for all the streams and
    passes each call the rows of the streams it labels.

    Args:
        expert: the NMPFC (its own memory of state-less calls is not used).
        n_streams: number of streams (e.g. environments times robots).
    """

    def __init__(self, expert: NMPFC, n_streams: int) -> None:
        self.expert = expert
        self.n_streams = n_streams
        self._state = expert.initial_state(n_streams)

    def reset(self) -> None:
        """Every stream starts afresh (new episodes)."""
        self._state = self.expert.initial_state(self.n_streams)

    def label(
        self, streams: NDArray[np.intp], observations: NDArray[np.float32]
    ) -> NDArray[np.float32]:
        """Expert actions ``(B, 3)`` for one observation ``(B, size)`` of each of ``streams``."""
        actions, state = self.expert.predict(observations, self._state.take(streams))
        self._state.put(streams, state)
        return actions


def check_roll_out_arguments(
    seeds: Sequence[int], student: Controller | None, beta: float, num_envs: int
) -> None:
    """The checks of :func:`roll_out`'s arguments (its ``Raises``)."""
    if len(seeds) == 0:
        raise ValueError("seeds must name at least one episode")
    if num_envs < 1:
        raise ValueError(f"num_envs must be at least 1, got {num_envs}")
    if not 0.0 <= beta <= 1.0:
        raise ValueError(f"beta must lie in [0, 1], got {beta}")
    if beta < 1.0 and student is None:
        raise ValueError("beta < 1 mixes in a student's actions: a student is required")


def roll_out(
    scenario: Scenario,
    env_config: EnvConfig,
    seeds: Sequence[int],
    *,
    student: Controller | None = None,
    beta: float = 1.0,
    mixing_seed: int = 0,
    num_envs: int = 4,
    iteration: int = 0,
    progress: bool = False,
    batched_worlds: bool = True,
) -> Demonstrations:
    """Play one episode per seed and return every agent-step labelled by the expert.

    Rows are ordered by episode, step, agent. The same arguments give the same rows, for any
    ``num_envs`` (the batched solve treats every row independently, and every episode has its
    own mixing stream); an episode's rows depend only on its seed, not on the other seeds.

    Args:
        scenario: the scenario to play.
        env_config: environment configuration.
        seeds: reset seed of each episode; episode ids are positions in this sequence.
        student: the policy mixed with the expert when ``beta < 1`` (its batched
            ``predict`` is called on all live robots at once, deterministically).
        beta: probability that the expert's action is the one executed, per step per robot.
        mixing_seed: seed of the draws that choose between expert and student (episode
            ``seed``'s stream is ``numpy.random.default_rng((mixing_seed, seed))``).
        num_envs: environments run in lockstep (their robots form one batched solve).
        iteration: stored in the ``iteration`` column.
        progress: show a progress bar over environment steps.
        batched_worlds: step each chunk's worlds as one
            :class:`envs.vector.BatchedTargetTracking` where it runs (same rows, faster),
            else as single envs.

    Raises:
        ValueError: no seeds, ``num_envs < 1``, ``beta`` outside ``[0, 1]``, or ``beta < 1``
            without a student.
    """
    check_roll_out_arguments(seeds, student, beta, num_envs)
    envs = [
        target_tracking_v3.parallel_env(scenario=scenario, config=env_config)
        for _ in range(min(num_envs, len(seeds)))
    ]
    # Every world of a chunk in one BatchedTargetTracking, which plays each as the single env
    # does; the single envs remain for what it does not run (robots terminated one by one).
    batched: dict[int, BatchedTargetTracking] = {}
    use_batched = (
        batched_worlds
        and compiled_chipmunk_supported()
        and not env_config.reward.terminate_on_contact
    )
    # Labelled as the expert runs, searching where a robot has no track (its search memory is
    # part of the state the labeller keeps per row).
    expert = NMPFC.from_env(envs[0])
    labeller = ExpertLabeller(expert, len(envs) * envs[0].n_robots)
    mixing = _Mixing(student, beta, mixing_seed)
    seed_array = np.asarray(seeds, dtype=np.int64)
    parts: list[dict[str, NDArray[np.generic]]] = []
    bar = tqdm(
        total=len(seeds) * envs[0].max_steps,
        desc=f"rollouts on {scenario.name}",
        unit="step",
        disable=not progress,
    )
    with bar:
        for first in range(0, len(seeds), len(envs)):
            episodes = np.arange(first, min(first + len(envs), len(seeds)))
            labeller.reset()
            mixing.reset(seed_array[episodes])
            if use_batched:
                if len(episodes) not in batched:
                    batched[len(episodes)] = BatchedTargetTracking(
                        scenario, len(episodes), env_config
                    )
                world_batch = batched[len(episodes)]
                world_observations, _ = world_batch.reset(seed=seed_array[episodes].tolist())
                steps = _lockstep_batched(world_batch, world_observations, labeller, mixing, bar)
            else:
                chunk = envs[: len(episodes)]
                observations = [
                    env.reset(seed=int(seed_array[episode]))[0]
                    for env, episode in zip(chunk, episodes, strict=True)
                ]
                steps = _lockstep(chunk, observations, labeller, mixing, bar)
            for rows in steps:
                local = np.asarray(rows["episode"], dtype=np.int64)
                rows["seed"] = seed_array[episodes[local]]
                rows["episode"] = episodes[local]
                parts.append(rows)
    # One canonical row order, whatever the number of environments in lockstep.
    columns: dict[str, Any] = {
        name: np.concatenate([part[name] for part in parts]) for name in parts[0]
    }
    order = np.lexsort((columns["agent"], columns["step"], columns["episode"]))
    columns = {name: values[order] for name, values in columns.items()}
    n = len(columns["episode"])
    layout = envs[0].layout
    return Demonstrations(
        max_team_size=layout.max_team_size,
        max_obstacles=layout.max_obstacles,
        scenario=np.full(n, scenario.name),
        iteration=np.full(n, iteration, dtype=np.int64),
        **columns,
    )


class _Mixing:
    """DAgger's choice between the expert's and the student's action, per step per robot.

    One random stream per episode, keyed by its reset seed.
    """

    def __init__(self, student: Controller | None, beta: float, mixing_seed: int) -> None:
        self.student = student
        self.beta = beta
        self.mixing_seed = mixing_seed
        self.rngs: list[np.random.Generator] = []

    def reset(self, seeds: NDArray[np.int64]) -> None:
        """New episodes, one per environment of the chunk, reset with ``seeds``."""
        self.rngs = [np.random.default_rng((self.mixing_seed, int(seed))) for seed in seeds]

    def choose(
        self,
        observations: NDArray[np.float32],
        labels: NDArray[np.float32],
        env_index: NDArray[np.int64],
    ) -> tuple[NDArray[np.float32], NDArray[np.bool_]]:
        """The executed actions and whether each one is the expert's.

        ``env_index`` gives each row's environment; rows of one environment are contiguous
        and in agent order.
        """
        if self.student is None or self.beta >= 1.0:
            return labels, np.ones(len(labels), dtype=bool)
        draws = np.empty(len(labels))
        for k, rng in enumerate(self.rngs):
            rows = env_index == k
            draws[rows] = rng.random(int(rows.sum()))
        expert_executed = draws < self.beta
        student_actions, _ = self.student.predict(observations, deterministic=True)
        return np.where(expert_executed[:, None], labels, student_actions), expert_executed


def _lockstep(
    chunk: list[TargetTrackingEnv],
    observations: list[dict[str, NDArray[np.float32]]],
    labeller: ExpertLabeller,
    mixing: _Mixing,
    bar: tqdm,
) -> Iterator[dict[str, NDArray[np.generic]]]:
    """Step freshly reset environments together until all are done; yield each step's rows.

    ``observations`` are those the resets returned. The ``episode`` column holds the
    environment's position in ``chunk``.
    """
    n_robots = chunk[0].n_robots
    while any(env.agents for env in chunk):
        live = [
            (k, i)
            for k, env in enumerate(chunk)
            for i, agent in enumerate(env.possible_agents)
            if agent in env.agents
        ]
        env_index = np.array([k for k, _ in live], dtype=np.int64)
        agent_index = np.array([i for _, i in live], dtype=np.int64)
        names = [chunk[k].possible_agents[i] for k, i in live]
        obs = np.stack([observations[k][name] for (k, _), name in zip(live, names, strict=True)])
        step = np.array([chunk[k].step_count for k, _ in live], dtype=np.int64)
        labels = labeller.label(env_index * n_robots + agent_index, obs)
        executed, expert_executed = mixing.choose(obs, labels, env_index)
        cost_terms = np.empty((len(live), len(TERM_KEYS)))
        for k, env in enumerate(chunk):
            rows = np.flatnonzero(env_index == k)
            if rows.size == 0:
                continue
            agents = [names[r] for r in rows]
            observations[k], _, _, _, infos = env.step(
                dict(zip(agents, executed[rows], strict=True))
            )
            cost_terms[rows] = [[infos[a][key] for key in COST_INFO_KEYS] for a in agents]
            bar.update(1)
        yield _rows(obs, labels, expert_executed, env_index, agent_index, step, cost_terms)
    # Environments that ended early would leave the bar short of its total.
    bar.update(sum(env.max_steps - env.step_count for env in chunk))


def _rows(
    obs: NDArray[np.floating],
    labels: NDArray[np.float32],
    expert_executed: NDArray[np.bool_],
    env_index: NDArray[np.int64],
    agent_index: NDArray[np.int64],
    step: NDArray[np.int64],
    cost_terms: NDArray[np.float64],
) -> dict[str, NDArray[np.generic]]:
    """One lockstep step's rows, keyed as :class:`Demonstrations`' fields."""
    return {
        "observations": obs.astype(np.float32),
        "actions": labels,
        "expert_executed": expert_executed,
        "episode": env_index,
        "agent": agent_index,
        "step": step,
        "cost_terms": cost_terms,
    }


def _lockstep_batched(
    batched: BatchedTargetTracking,
    observations: NDArray[np.float32],
    labeller: ExpertLabeller,
    mixing: _Mixing,
    bar: tqdm,
) -> Iterator[dict[str, NDArray[np.generic]]]:
    """:func:`_lockstep` on the worlds of a freshly reset batch: the same rows, each step's
    robots of every world labelled in one solve and the worlds stepped in one call."""
    n_worlds, n_robots = batched.num_envs, batched.n_robots
    env_index = np.repeat(np.arange(n_worlds, dtype=np.int64), n_robots)
    agent_index = np.tile(np.arange(n_robots, dtype=np.int64), n_worlds)
    streams = env_index * n_robots + agent_index
    for _ in range(batched.max_steps):
        obs = observations.reshape(n_worlds * n_robots, -1)
        step = np.repeat(batched.step_count, n_robots)
        labels = labeller.label(streams, obs)
        executed, expert_executed = mixing.choose(obs, labels, env_index)
        observations, _, _, _, infos = batched.step(executed.reshape(n_worlds, n_robots, 3))
        cost_terms = np.stack([infos[f"cost_{key}"].reshape(-1) for key in TERM_KEYS], axis=1)
        bar.update(n_worlds)
        yield _rows(obs, labels, expert_executed, env_index, agent_index, step, cost_terms)
