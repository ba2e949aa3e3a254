"""The scenario, environment and logging options shared by the learning command lines."""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

from baselines.scalars import check_tensorboard
from envs import EVALUATION_START_JITTER_M, EnvConfig, Scenario
from train.evaluation import build_scenario


@dataclass(frozen=True, kw_only=True)
class ScenarioOptions:
    """Which scenario to play, with the same overrides as ``python -m train evaluate``."""

    scenario: str = "paper_wall"
    """A registered scenario name (see ``envs.list_scenarios()``)."""
    scenario_file: Path | None = None
    """A scenario JSON file; overrides ``scenario``."""
    n_robots: int | None = None
    """Team size, for scenarios that take one (team_of_n)."""
    start_jitter_m: float | None = EVALUATION_START_JITTER_M
    """Perturb robot starts by up to this distance at each reset (m), so that episodes differ;
    None keeps the scenario's."""
    time_limit_s: float | None = None
    """Episode length (s); None keeps the scenario's."""
    env: EnvConfig = field(default_factory=EnvConfig)
    """Environment configuration (every field is an option, e.g. --env.rtdb.drop-probability)."""

    def build_scenario(self) -> Scenario:
        """The scenario with its overrides."""
        return build_scenario(
            self.scenario, self.scenario_file, self.n_robots, self.start_jitter_m, self.time_limit_s
        )


@dataclass(frozen=True, kw_only=True)
class LoggingOptions:
    """How a training command reports as it runs."""

    tensorboard: Path | None = None
    """TensorBoard log directory (none by default)."""
    progress: bool = True
    """Show progress bars."""

    def __post_init__(self) -> None:
        check_tensorboard(self.tensorboard, f"{type(self).__name__}.tensorboard")
