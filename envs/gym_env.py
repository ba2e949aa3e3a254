"""A Gymnasium single-agent view of the team: one robot learns, its teammates follow a policy.

``gymnasium.make("TargetTracking-v3", scenario="paper_wall", learner="robot_0")`` gives a
standard ``gymnasium.Env`` whose observation, action, reward and infos are those of the learner
in the multi-robot env; ``state()`` and ``state_space`` are the team's global state
(:mod:`envs.state`). ``scenario`` may be a registered name, a scenario JSON path or a dict (what
a saved spec, such as a Minari dataset's, holds), ``n_robots`` and ``max_cycles`` as in
:func:`envs.target_tracking_v3.parallel_env`. ``gymnasium.make("envs:TargetTracking-v3", ...)``
imports this package first, so it works without ``import envs``.

Teammates act through ``teammate_policy``:

- a name: ``"zero"`` (hold still), or a factory registered in the entry-point group
  :data:`TEAMMATE_POLICY_GROUP`: this package registers ``"nmpfc"`` (the default: the NMPFC
  expert) and ``"apf"`` (the potential field), and any installed package can add its own;
- a factory, a callable ``(team_env) -> policy``;
- a policy, any object with an SB3-style ``predict(observation, deterministic=True) -> (action,
  state)`` and ``reset(seed)``, shared by every teammate.

A name or a factory builds one policy per teammate (the NMPFC keeps a warm start per robot).
Names are resolved through package metadata, not imports, so this module, like all of
``envs``, imports nothing from the controllers above it.
"""

from __future__ import annotations

from importlib.metadata import entry_points
from typing import Any

import gymnasium
import numpy as np
from numpy.typing import NDArray

from envs.config import EnvConfig
from envs.env import TargetTrackingEnv
from envs.scenarios import ScenarioSpec

TEAMMATE_POLICY_GROUP = "nmpfc_tracking.teammate_policies"
"""Entry-point group of named teammate policies; each entry is a factory ``(team_env) -> policy``
(``pyproject.toml``'s ``[project.entry-points."nmpfc_tracking.teammate_policies"]``)."""


def teammate_policy_names() -> list[str]:
    """The names ``teammate_policy`` takes: ``zero`` and every registered factory."""
    return sorted({"zero", *(entry.name for entry in entry_points(group=TEAMMATE_POLICY_GROUP))})


class TargetTrackingGymEnv(gymnasium.Env[NDArray[np.float32], NDArray[np.float32]]):
    """One learned robot in :class:`envs.env.TargetTrackingEnv`."""

    metadata = {"render_modes": ["human", "rgb_array"], "render_fps": 25}

    def __init__(
        self,
        scenario: ScenarioSpec = "paper_wall",
        learner: str = "robot_0",
        teammate_policy: Any = "nmpfc",
        render_mode: str | None = None,
        config: EnvConfig | None = None,
        max_cycles: int | None = None,
        n_robots: int | None = None,
    ) -> None:
        self.team = TargetTrackingEnv(
            scenario=scenario,
            render_mode=render_mode,
            config=config,
            max_cycles=max_cycles,
            n_robots=n_robots,
        )
        if learner not in self.team.possible_agents:
            raise ValueError(f"learner must be one of {self.team.possible_agents}, got {learner!r}")
        self.learner = learner
        self.render_mode = render_mode
        self.observation_space = self.team.observation_space(learner)  # type: ignore[assignment]
        self.action_space = self.team.action_space(learner)  # type: ignore[assignment]
        self.state_space = self.team.state_space
        self.teammates = [a for a in self.team.possible_agents if a != learner]
        self._policies = {a: _make_policy(teammate_policy, self.team) for a in self.teammates}
        self._observations: dict[str, NDArray[np.float32]] = {}

    def reset(
        self, *, seed: int | None = None, options: dict[str, Any] | None = None
    ) -> tuple[NDArray[np.float32], dict[str, Any]]:
        super().reset(seed=seed)
        observations, infos = self.team.reset(seed=seed, options=options)
        for k, policy in enumerate(self._policies.values()):
            if policy is not None:
                policy.reset(None if seed is None else seed + 1 + k)
        self._observations = observations
        return observations[self.learner], infos[self.learner]

    def step(
        self, action: NDArray[np.float32]
    ) -> tuple[NDArray[np.float32], float, bool, bool, dict[str, Any]]:
        actions: dict[str, Any] = {self.learner: action}
        for agent in self.team.agents:
            if agent == self.learner:
                continue
            policy = self._policies[agent]
            if policy is None:
                actions[agent] = np.zeros(3, dtype=np.float32)
            else:
                actions[agent], _ = policy.predict(self._observations[agent], deterministic=True)
        observations, rewards, terminations, truncations, infos = self.team.step(actions)
        self._observations = observations
        return (
            observations[self.learner],
            rewards[self.learner],
            terminations[self.learner],
            truncations[self.learner],
            infos[self.learner],
        )

    def state(self) -> NDArray[np.float32]:
        """The team's true world state (:meth:`envs.env.TargetTrackingEnv.state`)."""
        return self.team.state()

    def render(self) -> NDArray[np.uint8] | None:
        return self.team.render()

    def close(self) -> None:
        self.team.close()


def _make_policy(spec: Any, team: TargetTrackingEnv) -> Any:
    if isinstance(spec, str):
        if spec == "zero":
            return None
        entries = [e for e in entry_points(group=TEAMMATE_POLICY_GROUP) if e.name == spec]
        if not entries:
            raise ValueError(
                f"teammate_policy must be one of {teammate_policy_names()}, a factory or a "
                f"policy, got {spec!r}"
            )
        spec = entries[0].load()
    if callable(spec) and not hasattr(spec, "predict"):
        spec = spec(team)
    if not hasattr(spec, "predict"):
        raise ValueError("teammate_policy must have a predict(observation, ...) method")
    return spec
