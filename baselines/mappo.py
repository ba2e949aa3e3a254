"""MAPPO and IPPO: PPO with one actor shared by every robot, in plain torch (CleanRL-style).

The actor acts on each robot's own observation, exactly the student's input, and is the
``ActorCriticPolicy`` of :func:`baselines.policy.build_policy`: a trained actor is saved as
a :class:`baselines.policy.LearnedPolicy` checkpoint (``kind`` ``mappo`` or ``ippo``) and plays
through ``python -m train evaluate --policy FILE`` like any student. It can start from a BC or
DAgger student. The critic is a separate network, and its input is what sets the two apart:

- **MAPPO** (``critic_input="state"``): the env's global ``state()``, the true world (a
  centralised critic; Yu et al., *The Surprising Effectiveness of PPO in Cooperative Multi-Agent
  Games*, 2022), with the robot's index one-hot so each robot gets its own value;
- **IPPO** (``critic_input="observation"``): the robot's own observation (de Witt et al., 2020).

What happens in one iteration, in the order of :func:`train_mappo`:

1. roll out ``n_steps`` steps of ``num_envs`` teams (every robot of every team acts from the
   same actor); a team whose episode ends is reset at once (same-step autoreset), and a
   truncated episode's last reward is bootstrapped with the critic's value of its final state;
2. generalised advantage estimation (GAE) per robot;
3. ``n_epochs`` passes of clipped-surrogate PPO over ``num_minibatches`` minibatches of robot-steps,
   with the value targets normalised by running statistics (the "value normalisation" of MAPPO:
   this task's returns run into the thousands), an entropy bonus and gradient clipping.

Robots that are done while their team goes on (``RewardConfig.terminate_on_contact``) are
masked out of the loss until the team resets. Everything is seeded by ``MAPPOConfig.seed``: the
same seed gives the same weights.
"""

from __future__ import annotations

import copy
import math
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any, Literal

import numpy as np
import torch
from numpy.typing import NDArray
from torch import nn
from torch.distributions.kl import kl_divergence
from tqdm import tqdm

from baselines.policy import (
    LearnedPolicy,
    ObservationScaler,
    PolicyArchitecture,
    action_gaussian,
    build_policy,
)
from envs import EnvConfig, Scenario
from envs.env import TargetTrackingEnv
from envs.validation import require_integers
from envs.vector import BatchedTargetTracking

CRITIC_INPUTS = ("state", "observation")


@dataclass(frozen=True, kw_only=True)
class MAPPOConfig:
    """MAPPO / IPPO settings. A robot-step is one robot acting once."""

    critic_input: Literal["state", "observation"] = "state"
    """``state``: MAPPO's centralised critic on ``env.state()``; ``observation``: IPPO."""
    total_robot_steps: int = 1_000_000
    """Robot-steps to train for (every robot of every team counts)."""
    num_envs: int = 64
    """Teams stepped together."""
    batched_env: bool = True
    """Step the teams as one :class:`envs.vector.BatchedTargetTracking` (every world in one
    compiled loop); False steps ``num_envs`` separate ``TargetTrackingEnv`` (the only choice
    under ``RewardConfig.terminate_on_contact``). Both give the same rollouts."""
    n_steps: int = 128
    """Steps of every team per iteration."""
    n_epochs: int = 5
    """Passes over each iteration's rollout."""
    num_minibatches: int = 4
    """Minibatches per pass."""
    learning_rate: float = 3e-4
    """Adam step size of actor and critic, annealed linearly to 0 when ``anneal_lr``."""
    anneal_lr: bool = True
    """Anneal the learning rate linearly to 0 over training."""
    gamma: float = 0.99
    """Discount per control period."""
    gae_lambda: float = 0.95
    """GAE's lambda."""
    clip_coef: float = 0.2
    """PPO's ratio clip."""
    ent_coef: float = 0.0
    """Weight of the entropy bonus."""
    vf_coef: float = 0.5
    """Weight of the value loss."""
    max_grad_norm: float = 0.5
    """Gradient-norm clip."""
    architecture: PolicyArchitecture = field(
        default_factory=lambda: PolicyArchitecture(hidden_sizes=(256, 256), activation="relu")
    )
    """The actor's shape (the students' shape; ignored when starting from a student)."""
    critic_hidden_sizes: tuple[int, ...] = (256, 256)
    """Hidden layer widths of the critic (ReLU)."""
    student_log_std: float | None = None
    """Starting from a student: set the actor's log standard deviation (log of normalised
    action units) to this, to explore more or less than the student's own (BC and DAgger fit
    it by likelihood to the expert's actions, so it is small); None keeps the student's."""
    critic_warmup_iterations: int = 0
    """Iterations at the start that train the critic only (the actor acts but does not
    learn), so that the first policy gradients use a fitted value; they count in the budget."""
    target_kl: float | None = None
    """Stop an iteration's update at the first minibatch whose approximate KL divergence from
    the rollout's policy exceeds this (per robot-step, nats); None never stops."""
    anchor_coef: float = 0.0
    """Weight of the KL divergence from the starting actor's Gaussian to the current one, per
    robot-step (keeps a student start near what it imitated); 0 disables it."""
    seed: int = 0
    """Seeds the networks, the action noise and the teams (team ``i`` resets with ``seed + i``,
    then continues its own generator)."""

    def __post_init__(self) -> None:
        if self.critic_input not in CRITIC_INPUTS:
            raise ValueError(
                f"MAPPOConfig.critic_input must be one of {CRITIC_INPUTS}, got "
                f"{self.critic_input!r}"
            )
        if not isinstance(self.batched_env, bool):
            raise ValueError(f"MAPPOConfig.batched_env must be a bool, got {self.batched_env!r}")
        require_integers(
            self, ("total_robot_steps", "num_envs", "n_steps", "n_epochs", "num_minibatches"), 1
        )
        for name in ("learning_rate", "clip_coef", "max_grad_norm"):
            value = getattr(self, name)
            if not (_real(value) and value > 0):
                raise ValueError(f"MAPPOConfig.{name} must be positive, got {value!r}")
        for name in ("ent_coef", "vf_coef"):
            value = getattr(self, name)
            if not (_real(value) and value >= 0):
                raise ValueError(f"MAPPOConfig.{name} must be non-negative, got {value!r}")
        for name in ("gamma", "gae_lambda"):
            value = getattr(self, name)
            if not (_real(value) and 0.0 < value <= 1.0):
                raise ValueError(f"MAPPOConfig.{name} must lie in (0, 1], got {value!r}")
        if not self.critic_hidden_sizes or not all(
            isinstance(w, int) and not isinstance(w, bool) and w >= 1
            for w in self.critic_hidden_sizes
        ):
            raise ValueError(
                "MAPPOConfig.critic_hidden_sizes must be one or more positive integers, got "
                f"{self.critic_hidden_sizes!r}"
            )
        if self.student_log_std is not None and not _real(self.student_log_std):
            raise ValueError(
                f"MAPPOConfig.student_log_std must be a finite number or None, got "
                f"{self.student_log_std!r}"
            )
        require_integers(self, ("critic_warmup_iterations",), 0)
        if self.target_kl is not None and not (_real(self.target_kl) and self.target_kl > 0):
            raise ValueError(
                f"MAPPOConfig.target_kl must be positive or None, got {self.target_kl!r}"
            )
        if not (_real(self.anchor_coef) and self.anchor_coef >= 0):
            raise ValueError(
                f"MAPPOConfig.anchor_coef must be non-negative, got {self.anchor_coef!r}"
            )
        if not isinstance(self.seed, int) or isinstance(self.seed, bool) or self.seed < 0:
            raise ValueError(f"MAPPOConfig.seed must be a non-negative integer, got {self.seed!r}")

    @property
    def algorithm(self) -> str:
        """``mappo`` or ``ippo``."""
        return "mappo" if self.critic_input == "state" else "ippo"


def _real(value: object) -> bool:
    return isinstance(value, int | float) and not isinstance(value, bool) and math.isfinite(value)


@dataclass
class IterationStats:
    """What one iteration did (for logs and learning curves)."""

    iteration: int
    robot_steps: int
    wall_time_s: float
    episodes: int
    """Episodes that ended during the iteration's rollout."""
    mean_episode_return: float
    """Mean per-robot return of those episodes (NaN if none ended)."""
    mean_episode_contacts: float
    """Mean contacts per robot per episode of those episodes (NaN if none ended)."""
    policy_loss: float
    value_loss: float
    entropy: float
    approx_kl: float
    clip_fraction: float
    anchor_kl: float = math.nan
    """Mean KL divergence from the starting actor (NaN when ``anchor_coef`` is 0)."""
    updates: int = 0
    """Minibatch steps taken (fewer than ``n_epochs * num_minibatches`` when ``target_kl``
    stopped the iteration's update)."""


@dataclass
class MAPPOResult:
    """The trained actor, its critic, and every iteration's statistics."""

    policy: LearnedPolicy
    critic: nn.Module
    history: list[IterationStats]
    evaluations: list[dict[str, Any]]
    """What ``evaluate`` returned, each with its ``robot_steps``."""


class RunningMeanStd(nn.Module):
    """Running mean and variance of value targets (Welford's parallel update), as buffers."""

    mean: torch.Tensor
    var: torch.Tensor
    count: torch.Tensor

    def __init__(self) -> None:
        super().__init__()
        self.register_buffer("mean", torch.zeros((), dtype=torch.float64))
        self.register_buffer("var", torch.ones((), dtype=torch.float64))
        self.register_buffer("count", torch.full((), 1e-4, dtype=torch.float64))

    def update(self, values: torch.Tensor) -> None:
        values = values.detach().to(torch.float64).flatten()
        batch_mean, batch_var, batch_count = (
            values.mean(),
            values.var(unbiased=False),
            values.numel(),
        )
        delta = batch_mean - self.mean
        total = self.count + batch_count
        self.mean += delta * batch_count / total
        self.var.copy_(
            (
                self.var * self.count
                + batch_var * batch_count
                + delta**2 * self.count * batch_count / total
            )
            / total
        )
        self.count.copy_(total)

    def normalise(self, values: torch.Tensor) -> torch.Tensor:
        return ((values - self.mean) / torch.sqrt(self.var + 1e-8)).to(values.dtype)

    def denormalise(self, values: torch.Tensor) -> torch.Tensor:
        return (values * torch.sqrt(self.var + 1e-8) + self.mean).to(values.dtype)


class Critic(nn.Module):
    """An MLP value function on standardised inputs, predicting a normalised value."""

    offset: torch.Tensor
    scale: torch.Tensor

    def __init__(self, input_size: int, hidden_sizes: tuple[int, ...]) -> None:
        super().__init__()
        layers: list[nn.Module] = []
        width = input_size
        for hidden in hidden_sizes:
            layers += [nn.Linear(width, hidden), nn.ReLU()]
            width = hidden
        layers.append(nn.Linear(width, 1))
        self.net = nn.Sequential(*layers)
        self.register_buffer("offset", torch.zeros(input_size))
        self.register_buffer("scale", torch.ones(input_size))
        self.returns = RunningMeanStd()

    def fit_inputs(self, inputs: NDArray[np.floating]) -> None:
        """Standardise inputs by the mean and spread of ``inputs`` (fixed from then on)."""
        spread = inputs.std(axis=0)
        self.offset.copy_(torch.as_tensor(inputs.mean(axis=0), dtype=torch.float32))
        self.scale.copy_(torch.as_tensor(np.where(spread > 1e-6, spread, 1.0), dtype=torch.float32))

    def forward(self, inputs: torch.Tensor) -> torch.Tensor:
        scaled = torch.clamp((inputs - self.offset) / self.scale, -10.0, 10.0)
        return self.net(scaled).squeeze(-1)


class Teams:
    """``num_envs`` copies of the team stepped in lockstep, as arrays over (team, robot).

    Same-step autoreset: when a team's episode ends, the observation returned for it is the first
    of its next episode, and the last one (with its state) is kept in ``final_observations`` /
    ``final_critic_inputs`` for bootstrapping.
    """

    def __init__(
        self, scenario: str | Scenario, num_envs: int, config: EnvConfig | None, critic_input: str
    ) -> None:
        self.envs = [TargetTrackingEnv(scenario=scenario, config=config) for _ in range(num_envs)]
        self.num_envs = num_envs
        first = self.envs[0]
        self.agents = first.possible_agents
        self.n_robots = len(self.agents)
        self.layout = first.layout
        self.critic_input = critic_input
        if critic_input == "state":
            self.critic_size = int(first.state_space.shape[0]) + self.n_robots
        else:
            self.critic_size = self.layout.size
        self.episode_return = np.zeros((num_envs, self.n_robots))

    def _critic_inputs(self, env: TargetTrackingEnv, obs: NDArray[np.float32]) -> NDArray:
        if self.critic_input == "observation":
            return obs
        return _state_rows(env.state()[None], self.n_robots)[0]

    def _rows(self, observations: dict[str, NDArray[np.float32]]) -> NDArray[np.float32]:
        rows = np.zeros((self.n_robots, self.layout.size), dtype=np.float32)
        for i, agent in enumerate(self.agents):
            if agent in observations:
                rows[i] = observations[agent]
        return rows

    def reset(self, seed: int) -> tuple[NDArray[np.float32], NDArray[np.float32]]:
        obs, critic = [], []
        for i, env in enumerate(self.envs):
            observations, _ = env.reset(seed=seed + i)
            rows = self._rows(observations)
            obs.append(rows)
            critic.append(self._critic_inputs(env, rows))
        self.alive = np.ones((len(self.envs), self.n_robots), dtype=bool)
        self.episode_return[:] = 0.0
        return np.stack(obs), np.stack(critic)

    def step(self, actions: NDArray[np.float32]) -> dict[str, NDArray[Any]]:
        """Step every team; arrays over (team, robot) keyed ``observations``, ``critic_inputs``,
        ``rewards``, ``terminated``, ``truncated``, ``acted`` (the robot was alive and acted),
        ``final_critic_inputs`` (where truncated), and ``ended`` episodes' returns."""
        num_envs = len(self.envs)
        out: dict[str, NDArray[Any]] = {
            "observations": np.zeros((num_envs, self.n_robots, self.layout.size), np.float32),
            "critic_inputs": np.zeros((num_envs, self.n_robots, self.critic_size), np.float32),
            "final_critic_inputs": np.zeros(
                (num_envs, self.n_robots, self.critic_size), np.float32
            ),
            "rewards": np.zeros((num_envs, self.n_robots)),
            "terminated": np.zeros((num_envs, self.n_robots), bool),
            "truncated": np.zeros((num_envs, self.n_robots), bool),
            "acted": self.alive.copy(),
        }
        ended_returns: list[float] = []
        ended_contacts: list[float] = []
        for e, env in enumerate(self.envs):
            step_actions = {a: actions[e, i] for i, a in enumerate(self.agents) if a in env.agents}
            observations, rewards, terminations, truncations, infos = env.step(step_actions)
            rows = self._rows(observations)
            for i, agent in enumerate(self.agents):
                if agent not in rewards:
                    continue
                out["rewards"][e, i] = rewards[agent]
                out["terminated"][e, i] = terminations[agent]
                out["truncated"][e, i] = truncations[agent] and not terminations[agent]
                self.episode_return[e, i] += rewards[agent]
                if terminations[agent] or truncations[agent]:
                    self.alive[e, i] = False
            if out["truncated"][e].any():
                out["final_critic_inputs"][e] = self._critic_inputs(env, rows)
            if not env.agents:
                ended_returns += self.episode_return[e].tolist()
                ended_contacts += env.episode_contacts.sum(axis=1).tolist()
                self.episode_return[e] = 0.0
                observations, _ = env.reset()
                rows = self._rows(observations)
                self.alive[e] = True
            out["observations"][e] = rows
            out["critic_inputs"][e] = self._critic_inputs(env, rows)
        out["ended_returns"] = np.array(ended_returns)
        out["ended_contacts"] = np.array(ended_contacts)
        return out


def _state_rows(states: NDArray[np.float32], n_robots: int) -> NDArray[np.float32]:
    """MAPPO's critic input ``(worlds, n_robots, state_size + n_robots)`` from the states
    ``(worlds, state_size)``: every robot's value from the same state, told apart by the
    robot's one-hot index."""
    worlds, size = states.shape
    out = np.empty((worlds, n_robots, size + n_robots), dtype=np.float32)
    out[:, :, :size] = states[:, None, :]
    out[:, :, size:] = np.eye(n_robots, dtype=np.float32)
    return out


class BatchedTeams:
    """:class:`Teams` over one :class:`envs.vector.BatchedTargetTracking`: the same rollouts
    (world ``i`` plays as team ``i``, bit for bit), every world stepped in one compiled call."""

    def __init__(
        self, scenario: str | Scenario, num_envs: int, config: EnvConfig | None, critic_input: str
    ) -> None:
        self.batched = BatchedTargetTracking(scenario, num_envs, config)
        self.num_envs = num_envs
        self.agents = list(self.batched.possible_agents)
        self.n_robots = self.batched.n_robots
        self.layout = self.batched.layout
        self.critic_input = critic_input
        state_size = self.batched.state_layout.size
        self.critic_size = (
            state_size + self.n_robots if critic_input == "state" else self.layout.size
        )
        self.episode_return = np.zeros((num_envs, self.n_robots))
        self.episode_contacts = np.zeros((num_envs, self.n_robots))
        self.alive = np.ones((num_envs, self.n_robots), dtype=bool)

    def _critic_inputs(
        self, observations: NDArray[np.float32], states: NDArray[np.float32] | None
    ) -> NDArray[np.float32]:
        if self.critic_input == "observation":
            return observations
        assert states is not None
        return _state_rows(states, self.n_robots)

    def _states(self) -> NDArray[np.float32] | None:
        return self.batched.state() if self.critic_input == "state" else None

    def reset(self, seed: int) -> tuple[NDArray[np.float32], NDArray[np.float32]]:
        observations, _ = self.batched.reset(seed=seed)
        self.episode_return[:] = 0.0
        self.episode_contacts[:] = 0.0
        return observations, self._critic_inputs(observations, self._states())

    def step(self, actions: NDArray[np.float32]) -> dict[str, NDArray[Any]]:
        """As :meth:`Teams.step`."""
        observations, rewards, terminated, truncated, infos = self.batched.step(actions)
        self.episode_return += rewards
        for key, value in infos.items():
            if key.startswith("contacts_"):
                self.episode_contacts += value
        truncated = truncated & ~terminated
        final_critic_inputs = np.zeros(
            (self.num_envs, self.n_robots, self.critic_size), dtype=np.float32
        )
        ended = np.zeros(self.num_envs, dtype=bool)
        if "_final_obs" in infos:
            ended = infos["_final_obs"]
            final_states = infos["final_state"] if self.critic_input == "state" else None
            final_critic_inputs[ended] = self._critic_inputs(infos["final_obs"], final_states)[
                ended
            ]
        out: dict[str, NDArray[Any]] = {
            "observations": observations,
            "critic_inputs": self._critic_inputs(observations, self._states()),
            "final_critic_inputs": final_critic_inputs,
            "rewards": rewards,
            "terminated": terminated,
            "truncated": truncated,
            "acted": self.alive.copy(),
            "ended_returns": self.episode_return[ended].reshape(-1).copy(),
            "ended_contacts": self.episode_contacts[ended].reshape(-1).copy(),
        }
        self.episode_return[ended] = 0.0
        self.episode_contacts[ended] = 0.0
        return out


def _log_prob_and_entropy(
    policy: Any, observations: torch.Tensor, actions: torch.Tensor
) -> tuple[torch.Tensor, torch.Tensor]:
    gaussian = action_gaussian(policy, observations)
    return gaussian.log_prob(actions).sum(-1), gaussian.entropy().sum(-1)


def train_mappo(
    scenario: str | Scenario,
    env_config: EnvConfig | None,
    config: MAPPOConfig,
    *,
    init_from: LearnedPolicy | None = None,
    evaluate: Callable[[LearnedPolicy], dict[str, Any]] | None = None,
    evaluate_every_robot_steps: int = 0,
    progress: bool = False,
    log: Callable[[IterationStats], None] | None = None,
) -> MAPPOResult:
    """Train MAPPO (or IPPO) on ``scenario``.

    Args:
        scenario: the scenario (name or :class:`envs.Scenario`).
        env_config: the env's configuration.
        config: the algorithm's settings.
        init_from: a BC or DAgger student to start the actor from (weights, observation
            statistics and log std); its architecture replaces ``config.architecture``.
        evaluate: called with the current actor at the start, every
            ``evaluate_every_robot_steps`` and at the end; its results are kept in order.
        evaluate_every_robot_steps: 0 evaluates at the start and the end only.
        progress: show a progress bar over robot-steps.
        log: called with every iteration's statistics.
    """
    torch.manual_seed(config.seed)
    np_random = np.random.default_rng(config.seed)
    teams: Teams | BatchedTeams = (BatchedTeams if config.batched_env else Teams)(
        scenario, config.num_envs, env_config, config.critic_input
    )
    layout = teams.layout
    architecture = init_from.architecture if init_from is not None else config.architecture
    policy = build_policy(layout, architecture)
    if init_from is not None:
        policy.load_state_dict(init_from.policy.state_dict())
        if config.student_log_std is not None:
            with torch.no_grad():
                policy.log_std.fill_(config.student_log_std)
    anchor = copy.deepcopy(policy) if config.anchor_coef > 0 else None
    critic = Critic(teams.critic_size, config.critic_hidden_sizes)
    actor_parameters = [
        *policy.mlp_extractor.policy_net.parameters(),
        *policy.action_net.parameters(),
        policy.log_std,
    ]
    optimiser = torch.optim.Adam(
        [*actor_parameters, *critic.net.parameters()], lr=config.learning_rate, eps=1e-5
    )
    kind = config.algorithm
    student = LearnedPolicy(
        policy,
        layout,
        architecture,
        {
            "kind": kind,
            "config": _plain(config),
            "from_student": init_from is not None,
            # Only the first resets are seeded; later episodes draw from the worlds' generators.
            "training_seeds": list(range(config.seed, config.seed + config.num_envs)),
        },
    )

    num_envs, n_robots = config.num_envs, teams.n_robots
    rows_per_step = num_envs * n_robots
    batch_rows = config.n_steps * rows_per_step
    iterations = max(1, config.total_robot_steps // batch_rows)
    minibatch_rows = max(1, batch_rows // config.num_minibatches)

    observations, critic_inputs = teams.reset(config.seed)
    if init_from is None:
        # Observation statistics from a first random-action rollout (BC students bring theirs).
        scaler: ObservationScaler = policy.features_extractor  # type: ignore[assignment]
        scaler.fit(_random_rollout_observations(teams, np_random, config.n_steps))
        observations, critic_inputs = teams.reset(config.seed)
    critic.fit_inputs(
        _random_rollout_critic_inputs(teams, np_random, config.n_steps, critic_inputs)
    )
    observations, critic_inputs = teams.reset(config.seed)

    buffers = {
        "observations": torch.zeros((config.n_steps, rows_per_step, layout.size)),
        "critic_inputs": torch.zeros((config.n_steps, rows_per_step, teams.critic_size)),
        "actions": torch.zeros((config.n_steps, rows_per_step, 3)),
        "log_probs": torch.zeros((config.n_steps, rows_per_step)),
        "rewards": torch.zeros((config.n_steps, rows_per_step)),
        "values": torch.zeros((config.n_steps, rows_per_step)),
        "acted": torch.zeros((config.n_steps, rows_per_step)),
        "episode_end": torch.zeros((config.n_steps, rows_per_step)),
    }
    history: list[IterationStats] = []
    evaluations: list[dict[str, Any]] = []
    robot_steps = 0
    next_evaluation = 0
    start = time.perf_counter()
    bar = tqdm(total=iterations * batch_rows, desc=kind, unit="robot-step", disable=not progress)

    def run_evaluation() -> None:
        if evaluate is not None:
            policy.set_training_mode(False)
            student.metadata["robot_steps"] = robot_steps
            evaluations.append({"robot_steps": robot_steps, **evaluate(student)})

    run_evaluation()
    if evaluate_every_robot_steps:
        next_evaluation = evaluate_every_robot_steps
    for iteration in range(iterations):
        if config.anneal_lr:
            for group in optimiser.param_groups:
                group["lr"] = config.learning_rate * (1.0 - iteration / iterations)
        ended_returns: list[NDArray[np.float64]] = []
        ended_contacts: list[NDArray[np.float64]] = []
        policy.set_training_mode(False)
        for t in range(config.n_steps):
            obs_rows = torch.as_tensor(observations.reshape(rows_per_step, -1))
            critic_rows = torch.as_tensor(critic_inputs.reshape(rows_per_step, -1))
            with torch.no_grad():
                gaussian = action_gaussian(policy, obs_rows)
                actions = gaussian.sample()
                log_probs = gaussian.log_prob(actions).sum(-1)
                values = critic.returns.denormalise(critic(critic_rows))
            out = teams.step(np.clip(actions.numpy(), -1.0, 1.0).reshape(num_envs, n_robots, 3))
            rewards = torch.as_tensor(out["rewards"].reshape(rows_per_step), dtype=torch.float32)
            truncated = out["truncated"].reshape(rows_per_step)
            if truncated.any():
                # A timeout is not a terminal state: bootstrap from the final state's value.
                final = torch.as_tensor(out["final_critic_inputs"].reshape(rows_per_step, -1))
                with torch.no_grad():
                    final_values = critic.returns.denormalise(critic(final))
                rewards = rewards + config.gamma * final_values * torch.as_tensor(truncated)
            buffers["observations"][t] = obs_rows
            buffers["critic_inputs"][t] = critic_rows
            buffers["actions"][t] = actions
            buffers["log_probs"][t] = log_probs
            buffers["values"][t] = values
            buffers["rewards"][t] = rewards
            buffers["acted"][t] = torch.as_tensor(out["acted"].reshape(rows_per_step))
            ended = out["terminated"] | out["truncated"]
            buffers["episode_end"][t] = torch.as_tensor(ended.reshape(rows_per_step))
            observations, critic_inputs = out["observations"], out["critic_inputs"]
            ended_returns.append(out["ended_returns"])
            ended_contacts.append(out["ended_contacts"])
        robot_steps += batch_rows
        bar.update(batch_rows)

        with torch.no_grad():
            last_rows = torch.as_tensor(critic_inputs.reshape(rows_per_step, -1))
            advantages = generalised_advantages(
                buffers["rewards"],
                buffers["values"],
                buffers["episode_end"],
                critic.returns.denormalise(critic(last_rows)),
                config.gamma,
                config.gae_lambda,
            )
            returns = advantages + buffers["values"]

        flat = {key: value.reshape(batch_rows, *value.shape[2:]) for key, value in buffers.items()}
        flat_advantages, flat_returns = advantages.reshape(-1), returns.reshape(-1)
        mask = flat["acted"] > 0
        critic.returns.update(flat_returns[mask])
        normalised_returns = critic.returns.normalise(flat_returns)
        policy.set_training_mode(True)
        warming_up = iteration < config.critic_warmup_iterations
        losses: dict[str, list[float]] = {
            k: [] for k in ("pg", "v", "ent", "kl", "clip", "anchor_kl")
        }
        generator = torch.Generator().manual_seed(config.seed * 100_003 + iteration)
        updates, stopped = 0, False
        for _ in range(config.n_epochs):
            if stopped:
                break
            order = torch.randperm(batch_rows, generator=generator)
            for begin in range(0, batch_rows, minibatch_rows):
                rows = order[begin : begin + minibatch_rows]
                weight = flat["acted"][rows]
                if weight.sum() == 0:
                    continue
                new_log_prob, entropy = _log_prob_and_entropy(
                    policy, flat["observations"][rows], flat["actions"][rows]
                )
                log_ratio = new_log_prob - flat["log_probs"][rows]
                ratio = log_ratio.exp()
                adv = flat_advantages[rows]
                adv = (adv - adv[weight > 0].mean()) / (adv[weight > 0].std() + 1e-8)
                surrogate = torch.max(
                    -adv * ratio,
                    -adv * torch.clamp(ratio, 1 - config.clip_coef, 1 + config.clip_coef),
                )
                value = critic(flat["critic_inputs"][rows])
                value_loss = 0.5 * (value - normalised_returns[rows]) ** 2
                loss = config.vf_coef * _masked_mean(value_loss, weight)
                if not warming_up:
                    loss = (
                        loss
                        + _masked_mean(surrogate, weight)
                        - config.ent_coef * _masked_mean(entropy, weight)
                    )
                if anchor is not None and not warming_up:
                    with torch.no_grad():
                        reference = action_gaussian(anchor, flat["observations"][rows])
                    current = action_gaussian(policy, flat["observations"][rows])
                    divergence = kl_divergence(reference, current).sum(-1)
                    loss = loss + config.anchor_coef * _masked_mean(divergence, weight)
                    losses["anchor_kl"].append(float(_masked_mean(divergence.detach(), weight)))
                if config.target_kl is not None and not warming_up:
                    with torch.no_grad():
                        kl = float(_masked_mean((ratio - 1) - log_ratio, weight))
                    if kl > config.target_kl:
                        # PPO's clip does not bound the step when the action noise is small:
                        # a BC student's is, and one epoch can move its mean by many deviations.
                        stopped = True
                        break
                optimiser.zero_grad()
                loss.backward()
                nn.utils.clip_grad_norm_(
                    [*actor_parameters, *critic.net.parameters()], config.max_grad_norm
                )
                optimiser.step()
                updates += 1
                with torch.no_grad():
                    losses["pg"].append(float(_masked_mean(surrogate, weight)))
                    losses["v"].append(float(_masked_mean(value_loss, weight)))
                    losses["ent"].append(float(_masked_mean(entropy, weight)))
                    losses["kl"].append(float(_masked_mean((ratio - 1) - log_ratio, weight)))
                    losses["clip"].append(
                        float(_masked_mean(((ratio - 1).abs() > config.clip_coef).float(), weight))
                    )
        policy.set_training_mode(False)
        returns_ended = np.concatenate(ended_returns)
        contacts_ended = np.concatenate(ended_contacts)
        stats = IterationStats(
            iteration=iteration,
            robot_steps=robot_steps,
            wall_time_s=time.perf_counter() - start,
            episodes=len(returns_ended) // n_robots,
            mean_episode_return=float(returns_ended.mean()) if len(returns_ended) else math.nan,
            mean_episode_contacts=float(contacts_ended.mean()) if len(contacts_ended) else math.nan,
            policy_loss=float(np.mean(losses["pg"])) if losses["pg"] else math.nan,
            value_loss=float(np.mean(losses["v"])) if losses["v"] else math.nan,
            entropy=float(np.mean(losses["ent"])) if losses["ent"] else math.nan,
            approx_kl=float(np.mean(losses["kl"])) if losses["kl"] else math.nan,
            clip_fraction=float(np.mean(losses["clip"])) if losses["clip"] else math.nan,
            anchor_kl=float(np.mean(losses["anchor_kl"])) if losses["anchor_kl"] else math.nan,
            updates=updates,
        )
        history.append(stats)
        if log is not None:
            log(stats)
        if evaluate_every_robot_steps and robot_steps >= next_evaluation:
            if iteration < iterations - 1:
                run_evaluation()
            next_evaluation += evaluate_every_robot_steps
    bar.close()
    run_evaluation()
    student.metadata["robot_steps"] = robot_steps
    return MAPPOResult(policy=student, critic=critic, history=history, evaluations=evaluations)


def generalised_advantages(
    rewards: torch.Tensor,
    values: torch.Tensor,
    episode_end: torch.Tensor,
    next_value: torch.Tensor,
    gamma: float,
    gae_lambda: float,
) -> torch.Tensor:
    """GAE (Schulman et al., 2016) over a rollout ``(T, rows)``.

    Args:
        rewards: reward of each step (a truncated step's already includes the bootstrap).
        values: the critic's value of each step's input.
        episode_end: 1 where the step ended the row's episode (terminated or truncated).
        next_value: the value after the last step ``(rows,)``.
        gamma: discount.
        gae_lambda: GAE's lambda.
    """
    advantages = torch.zeros_like(rewards)
    last = torch.zeros_like(next_value)
    for t in reversed(range(rewards.shape[0])):
        not_end = 1.0 - episode_end[t]
        following = next_value if t == rewards.shape[0] - 1 else values[t + 1]
        delta = rewards[t] + gamma * following * not_end - values[t]
        last = delta + gamma * gae_lambda * not_end * last
        advantages[t] = last
    return advantages


def _masked_mean(values: torch.Tensor, weight: torch.Tensor) -> torch.Tensor:
    return (values * weight).sum() / weight.sum()


def _random_rollout_observations(
    teams: Teams | BatchedTeams, np_random: np.random.Generator, steps: int
) -> NDArray[np.float32]:
    rows = []
    for _ in range(steps):
        actions = np_random.uniform(-1, 1, (teams.num_envs, teams.n_robots, 3)).astype(np.float32)
        rows.append(teams.step(actions)["observations"].reshape(-1, teams.layout.size))
    return np.concatenate(rows)


def _random_rollout_critic_inputs(
    teams: Teams | BatchedTeams,
    np_random: np.random.Generator,
    steps: int,
    first: NDArray[np.float32],
) -> NDArray[np.float32]:
    rows = [first.reshape(-1, teams.critic_size)]
    for _ in range(steps):
        actions = np_random.uniform(-1, 1, (teams.num_envs, teams.n_robots, 3)).astype(np.float32)
        rows.append(teams.step(actions)["critic_inputs"].reshape(-1, teams.critic_size))
    return np.concatenate(rows)


def _plain(config: MAPPOConfig) -> dict[str, Any]:
    """The config as plain JSON values (for the checkpoint's metadata)."""
    values = {name: getattr(config, name) for name in config.__dataclass_fields__}
    values["architecture"] = {
        "hidden_sizes": list(config.architecture.hidden_sizes),
        "activation": config.architecture.activation,
        "log_std_init": config.architecture.log_std_init,
    }
    values["critic_hidden_sizes"] = list(config.critic_hidden_sizes)
    return values
