"""DAgger (Ross, Gordon and Bagnell, 2011) with the NMPFC as the expert.

Iteration 0 trains a student by behaviour cloning on expert rollouts (or given demonstrations).
Iteration ``i >= 1`` rolls out the mixture policy: per step and per robot the expert's action is
executed with probability ``beta_i = beta0 * beta_decay ** i``, the student's otherwise; every
visited observation is labelled with the expert's action for it (:mod:`baselines.rollout`), the
rows are added to the data set and the student is retrained on all of it, starting from the
previous student's weights (and keeping its observation statistics, fitted in iteration 0), or,
with ``warm_start=False``, from fresh weights as in the original algorithm.

Reset seeds: iteration 0's episode ``k`` uses ``seed + k``; iteration ``i``'s uses
``seed + i * SEED_STRIDE + k``. Held-out evaluation seeds are the caller's.

With a ``checkpoint_dir`` each finished iteration leaves its student, the rows it added and the
log there, and a run started again on the same directory with the same settings goes on after
the last finished iteration, with the results an unstopped run gives (every iteration's
rollouts and training are seeded by the iteration alone).
"""

from __future__ import annotations

import json
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from baselines.bc import BCConfig, train_bc
from baselines.dataset import Demonstrations, load_demonstrations, save_demonstrations
from baselines.policy import LearnedPolicy
from baselines.rollout import roll_out
from baselines.scalars import summary_writer
from envs import EnvConfig, ObservationLayout, Scenario
from envs.files import write_text_atomic
from envs.validation import require_integers

SEED_STRIDE = 100_000
"""Reset seeds of one iteration's episodes start this far from the previous iteration's."""


@dataclass(frozen=True, kw_only=True)
class DAggerConfig:
    """DAgger settings."""

    iterations: int = 5
    """Mixture-policy rounds after iteration 0 (0: behaviour cloning only)."""
    expert_episodes: int = 20
    """Expert episodes of iteration 0, when no demonstrations are given."""
    episodes_per_iteration: int = 10
    """Episodes rolled out with the mixture policy in each later iteration."""
    beta0: float = 1.0
    """Scale of the expert-execution probability ``beta_i = beta0 * beta_decay ** i``."""
    beta_decay: float = 0.5
    """Per-iteration factor of the expert-execution probability."""
    seed: int = 0
    """Seeds the episodes, the mixing draws and (through ``bc.seed``) training."""
    num_envs: int = 4
    """Environments run in lockstep (one batched NMPFC solve per step)."""
    bc: BCConfig = field(default_factory=BCConfig)
    """Training of each iteration's student."""
    warm_start: bool = True
    """Start each iteration's training from the previous student (faster); False trains a new
    network on the aggregate every iteration (observation statistics refitted)."""

    def __post_init__(self) -> None:
        require_integers(self, ("iterations",), 0)
        require_integers(self, ("expert_episodes", "episodes_per_iteration", "num_envs"), 1)
        for name in ("beta0", "beta_decay"):
            value = getattr(self, name)
            if not 0.0 <= value <= 1.0:
                raise ValueError(f"DAggerConfig.{name} must lie in [0, 1], got {value!r}")

    def beta(self, iteration: int) -> float:
        """Probability that the expert's action is executed in ``iteration`` (1 for 0)."""
        return 1.0 if iteration == 0 else self.beta0 * self.beta_decay**iteration


@dataclass(frozen=True)
class DAggerResult:
    """The last student, every iteration's student, the aggregated data and the log."""

    policy: LearnedPolicy
    demonstrations: Demonstrations
    log: tuple[dict[str, Any], ...]
    """One row per iteration."""
    students: tuple[LearnedPolicy, ...] = ()
    """The student of iteration ``i`` at position ``i`` (the last is ``policy``)."""


RollOut = Callable[..., Demonstrations]
"""Plays episodes and labels them by the expert, as :func:`baselines.roll_out`."""

StudentEvaluator = Callable[[LearnedPolicy], dict[str, Any]]
"""Measures a student (e.g. success rate on held-out seeds); its dict joins the log row."""


def run_dagger(
    scenario: Scenario,
    env_config: EnvConfig,
    config: DAggerConfig,
    *,
    demonstrations: Demonstrations | None = None,
    evaluate: StudentEvaluator | None = None,
    tensorboard_dir: Path | None = None,
    progress: bool = False,
    rollouts: RollOut = roll_out,
    checkpoint_dir: Path | None = None,
) -> DAggerResult:
    """Run DAgger on ``scenario``.

    Args:
        scenario: where the student is rolled out.
        env_config: environment configuration.
        config: DAgger settings.
        demonstrations: iteration 0's data instead of ``config.expert_episodes`` expert
            rollouts (must match the environment's observation layout).
        evaluate: called on every iteration's student; its values join that iteration's log
            row and, when numeric, TensorBoard.
        tensorboard_dir: TensorBoard logs: ``iteration_<i>/`` per student, ``dagger/`` for the
            per-iteration values.
        progress: show progress bars.
        rollouts: plays and labels the episodes; :func:`baselines.roll_out` or a function with
            its signature and results that runs them elsewhere (``train.collect.roll_out_on``).
        checkpoint_dir: where every finished iteration is kept (``iteration_<k>.pt``, the rows
            it added ``data_<k>.npz``, ``log.json``), and from where a stopped run goes on;
            None keeps nothing.
    """
    layout = ObservationLayout(env_config.max_team_size, env_config.max_obstacles_observed)
    if demonstrations is not None:
        demonstrations.check_layout(layout)
    checkpoints = (
        None
        if checkpoint_dir is None
        else _Checkpoints(checkpoint_dir, scenario, env_config, config)
    )
    resumed = None if checkpoints is None else checkpoints.load(layout)
    log: list[dict[str, Any]] = []
    with summary_writer(None if tensorboard_dir is None else tensorboard_dir / "dagger") as writer:
        reporting = _Reporting(evaluate, tensorboard_dir, writer, progress)
        if resumed is not None:
            data, students, log = resumed
            student = students[-1]
        else:
            if demonstrations is None:
                seeds = [config.seed + k for k in range(config.expert_episodes)]
                data = rollouts(
                    scenario, env_config, seeds, num_envs=config.num_envs, progress=progress
                )
            else:
                data = demonstrations
            student, row = _train_iteration(data, config, 0, None, reporting)
            log.append(row)
            students = [student]
            if checkpoints is not None:
                checkpoints.save(student, data, log)
        for iteration in range(len(students), config.iterations + 1):
            base = config.seed + iteration * SEED_STRIDE
            added = rollouts(
                scenario,
                env_config,
                [base + k for k in range(config.episodes_per_iteration)],
                student=student,
                beta=config.beta(iteration),
                mixing_seed=base,
                num_envs=config.num_envs,
                iteration=iteration,
                progress=progress,
            )
            data = data.concatenate(added)
            student, row = _train_iteration(data, config, iteration, student, reporting)
            log.append(row)
            students.append(student)
            if checkpoints is not None:
                checkpoints.save(student, added, log)
    for k, trained in enumerate(students):
        trained.metadata.update(
            {"dagger_iterations": config.iterations, "dagger_iteration": k, "dagger_log": log}
        )
    return DAggerResult(
        policy=student, demonstrations=data, log=tuple(log), students=tuple(students)
    )


class _Checkpoints:
    """A run's finished iterations on disk: each student, the rows each added, and the log,
    which is written last and so marks an iteration as finished.

    Each iteration writes only its own rows, so the data already written is not written again
    (a long run's aggregate grows with every iteration); files of an iteration the log does not
    list are left over from a stopped run and are overwritten when it goes on.
    """

    def __init__(
        self, directory: Path, scenario: Scenario, env_config: EnvConfig, config: DAggerConfig
    ) -> None:
        self.directory = Path(directory)
        # What the run's results depend on, besides the demonstrations and the environment,
        # as it reads back from JSON.
        settings = {"scenario": scenario.to_dict(), "env": repr(env_config), "config": repr(config)}
        self.settings = json.loads(json.dumps(settings))

    def student_path(self, iteration: int) -> Path:
        return self.directory / f"iteration_{iteration}.pt"

    def data_path(self, iteration: int) -> Path:
        return self.directory / f"data_{iteration}.npz"

    def save(
        self, student: LearnedPolicy, added: Demonstrations, log: list[dict[str, Any]]
    ) -> None:
        """Keep the iteration ``len(log) - 1`` just finished: its student, the rows it added to
        the data and the log."""
        self.directory.mkdir(parents=True, exist_ok=True)
        student.save(self.student_path(len(log) - 1), kind="dagger")
        save_demonstrations(added, self.data_path(len(log) - 1))
        state = {"settings": self.settings, "log": log}
        write_text_atomic(self.directory / "log.json", json.dumps(state, indent=1) + "\n")

    def load(
        self, layout: ObservationLayout
    ) -> tuple[Demonstrations, list[LearnedPolicy], list[dict[str, Any]]] | None:
        """The finished iterations of a stopped run (None if there are none)."""
        path = self.directory / "log.json"
        if not path.exists():
            return None
        state = json.loads(path.read_text())
        if state.get("settings") != self.settings:
            raise ValueError(
                f"checkpoint_dir {self.directory} holds a DAgger run with other settings "
                f"(scenario, EnvConfig or DAggerConfig); remove it or choose another directory"
            )
        if not self.data_path(0).exists() and (self.directory / "data.npz").exists():
            raise ValueError(
                f"checkpoint_dir {self.directory} holds a DAgger run kept as one data.npz, as "
                "earlier versions kept it; remove it or choose another directory"
            )
        log = list(state["log"])
        students = [LearnedPolicy.load(self.student_path(k), layout) for k in range(len(log))]
        # Joined as the run joined them, one iteration at a time, for the same episode ids.
        data = load_demonstrations(self.data_path(0), layout)
        for k in range(1, len(log)):
            data = data.concatenate(load_demonstrations(self.data_path(k), layout))
        return data, students, log


@dataclass(frozen=True)
class _Reporting:
    """Where each iteration reports: the evaluator, TensorBoard, progress bars."""

    evaluate: StudentEvaluator | None
    tensorboard_dir: Path | None
    writer: Any
    progress: bool


def _train_iteration(
    data: Demonstrations,
    config: DAggerConfig,
    iteration: int,
    init_from: LearnedPolicy | None,
    reporting: _Reporting,
) -> tuple[LearnedPolicy, dict[str, Any]]:
    """Train the iteration's student on all the data so far; its log row."""
    logs = reporting.tensorboard_dir
    trained = train_bc(
        data,
        config.bc,
        init_from=init_from if config.warm_start else None,
        tensorboard_dir=None if logs is None else logs / f"iteration_{iteration}",
        progress=reporting.progress,
    )
    added = data.iteration == iteration
    row: dict[str, Any] = {
        "iteration": iteration,
        "beta": config.beta(iteration),
        "new_samples": int(added.sum()),
        "samples": len(data),
        "episodes": data.n_episodes,
        "student_action_fraction": (
            float(np.mean(~data.expert_executed[added])) if added.any() else 0.0
        ),
        **trained.summary(),
    }
    if reporting.evaluate is not None:
        row.update(reporting.evaluate(trained.policy))
    if reporting.writer is not None:
        for name, value in row.items():
            if isinstance(value, int | float) and not isinstance(value, bool):
                reporting.writer.add_scalar(f"dagger/{name}", value, iteration)
    return trained.policy, row
