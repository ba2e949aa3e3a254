"""DAgger: ``python -m train dagger --scenario paper_wall --iterations 5 --out dagger.pt``.

Runs :func:`baselines.run_dagger` and measures every iteration's student on validation seeds
with the evaluation harness (:func:`train.evaluation.play_episodes`, :mod:`train.metrics`), the
NMPFC on the same seeds as the reference. Writes the kept student's checkpoint (by default the
iteration with the best validation success: DAgger's students vary a lot from one iteration to
the next) and the log next to it (``dagger.json``, ``dagger.md``). Validation seeds are neither
training seeds nor the benchmark's held-out seeds, so the choice is not made on test episodes.

With ``--backend ray`` the labelled rollouts and the validation episodes are Ray tasks; the
data, the students and the log are those of the local backend (bar wall-clock times).
"""

from __future__ import annotations

import functools
import json
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Annotated, Any, Literal

import tyro
from tqdm import tqdm

from baselines import (
    DAggerConfig,
    LearnedPolicy,
    load_demonstrations,
    run_dagger,
    save_demonstrations,
)
from baselines.dagger import SEED_STRIDE
from envs import EnvConfig, ObservationLayout, Scenario
from envs.files import check_output_file, write_text_atomic
from train.backends import LOCAL, STUDENT_FILE, BackendOptions, pack_learned_policy
from train.collect import roll_out_on
from train.evaluation import EpisodeSetup, PolicySource, SharedPolicy, play_episodes
from train.metrics import ConvergenceCriteria
from train.scenario_options import LoggingOptions, ScenarioOptions

VALIDATION_SEED = 500_000_000
"""Default first validation seed: far from the training seeds (``baselines.dagger``) and below
the benchmark's held-out seeds (``train.benchmark.HELD_OUT_SEED``)."""

TABLE_COLUMNS = (
    "iteration",
    "beta",
    "samples",
    "student_action_fraction",
    "validation_nll",
    "validation_action_mse",
    "success_rate",
    "converged_rate",
    "episodes_with_contact",
)


@dataclass(frozen=True, kw_only=True)
class DAggerArgs(ScenarioOptions, LoggingOptions):
    """Train a policy with DAgger, the NMPFC as the expert."""

    demos: Path | None = None
    """Iteration 0's data (``python -m train collect``) instead of fresh expert rollouts."""
    out: Path = Path("runs/dagger.pt")
    """Checkpoint of the kept student (see ``keep``); the log is written next to it (.json,
    .md), every iteration's student in ``<stem>_iterations/``, with the rows it added and the
    log after each iteration: run the same command again and a stopped run goes on there."""
    eval_episodes: int = 5
    """Validation episodes on which every student is measured (0: no measurement)."""
    eval_seed: int = VALIDATION_SEED
    """Validation episode k is reset with seed ``eval_seed + k``: apart from the training
    seeds, and by default from the benchmark's held-out seeds (from 1e9), so that choosing
    the best iteration does not look at the test episodes."""
    keep: Literal["best", "last"] = "best"
    """Which student to write: the one with the highest validation success rate (ties: fewer
    episodes with contact, then the later iteration), or the last one. ``best`` needs
    ``eval_episodes > 0``."""
    evaluate_expert: bool = True
    """Measure the NMPFC on the validation seeds too, as the reference."""
    save_demos: Path | None = None
    """Also write the aggregated data set here."""
    criteria: ConvergenceCriteria = field(default_factory=ConvergenceCriteria)
    backend: Annotated[BackendOptions, tyro.conf.arg(name="")] = field(
        default_factory=BackendOptions
    )
    """Where the rollouts and validation episodes run (``--backend ray``: Ray tasks)."""
    dagger: Annotated[DAggerConfig, tyro.conf.arg(name="")] = field(default_factory=DAggerConfig)

    def __post_init__(self) -> None:
        super().__post_init__()
        if self.eval_episodes < 0:
            raise ValueError(f"DAggerArgs.eval_episodes must be >= 0, got {self.eval_episodes}")
        if self.keep == "best" and self.eval_episodes == 0:
            raise ValueError(
                "DAggerArgs.keep='best' chooses by validation success: set eval_episodes > 0 "
                "or keep='last'"
            )
        config = self.dagger
        training = set(range(config.seed, config.seed + config.expert_episodes))
        for iteration in range(1, config.iterations + 1):
            base = config.seed + iteration * SEED_STRIDE
            training.update(range(base, base + config.episodes_per_iteration))
        if training & set(self.validation_seeds):
            raise ValueError(
                "DAggerArgs.eval_seed: the validation seeds overlap the training seeds"
            )

    @property
    def validation_seeds(self) -> list[int]:
        return [self.eval_seed + k for k in range(self.eval_episodes)]


def seeds_measure(
    scenario: Scenario,
    env_config: EnvConfig,
    seeds: list[int],
    criteria: ConvergenceCriteria,
    backend: BackendOptions = LOCAL,
) -> Callable[[str | LearnedPolicy], dict[str, Any]]:
    """A function measuring a policy on ``seeds`` with the evaluation harness.

    The function takes a built-in policy name (e.g. ``nmpfc``: one controller per robot) or a
    student, shared by every robot.
    """

    def measure(policy: str | LearnedPolicy) -> dict[str, Any]:
        if isinstance(policy, str):
            source = PolicySource.of(policy, backend)
        elif backend.is_local:
            source = PolicySource("student", factory=SharedPolicy(policy))
        else:
            source = PolicySource(STUDENT_FILE, payload=pack_learned_policy(policy))
        setup = EpisodeSetup(
            scenario=scenario, env_config=env_config, policy=source, criteria=criteria
        )
        result = play_episodes(setup, seeds, backend)
        time_to_converge: dict[str, float | None] = result["time_to_converge_s"]  # type: ignore[assignment]
        return {
            "success_rate": result["success_rate"],
            "converged_rate": result["converged_rate"],
            "episodes_with_contact": result["episodes_with_contact"],
            "time_to_converge_median_s": time_to_converge["median"],
            "distance_error_m": result["distance_error_m"],
            "failed_seeds": result["failed_seeds"],
        }

    return measure


def _report(label: str, result: dict[str, Any]) -> None:
    tqdm.write(
        f"{label}: success {result['success_rate']:.0%}, converged {result['converged_rate']:.0%},"
        f" episodes with contact {result['episodes_with_contact']}"
    )


def _reporting(
    measure: Callable[[str | LearnedPolicy], dict[str, Any]],
) -> Callable[[LearnedPolicy], dict[str, Any]]:
    """``measure`` that also prints each iteration's validation result as it comes."""
    iteration = 0

    def reported(policy: LearnedPolicy) -> dict[str, Any]:
        nonlocal iteration
        result = measure(policy)
        _report(f"iteration {iteration} student", result)
        iteration += 1
        return result

    return reported


def dagger(args: DAggerArgs) -> dict[str, Any]:
    """Run DAgger, write the checkpoint and the log, and return the log."""
    for path in (args.out, args.out.with_suffix(".json"), args.out.with_suffix(".md")):
        check_output_file(path, "--out")
    if args.save_demos is not None:
        check_output_file(args.save_demos, "--save-demos")
    start = time.perf_counter()
    scenario = args.build_scenario()
    layout = ObservationLayout(args.env.max_team_size, args.env.max_obstacles_observed)
    demonstrations = None if args.demos is None else load_demonstrations(args.demos, layout)
    expert: dict[str, Any] | None = None
    reported = None
    if args.eval_episodes:
        measure = seeds_measure(
            scenario, args.env, args.validation_seeds, args.criteria, args.backend
        )
        if args.evaluate_expert:
            # One NMPFC per robot: each keeps its own warm start.
            expert = measure("nmpfc")
            _report("NMPFC (expert)", expert)
        reported = _reporting(measure)
    result = run_dagger(
        scenario,
        args.env,
        args.dagger,
        demonstrations=demonstrations,
        evaluate=reported,
        tensorboard_dir=args.tensorboard,
        progress=args.progress,
        rollouts=functools.partial(roll_out_on, args.backend),
        checkpoint_dir=iteration_checkpoint(args.out, 0).parent,
    )
    kept = len(result.log) - 1 if args.keep == "last" else best_iteration(result.log)
    result.students[kept].save(args.out, kind="dagger")
    for k, student in enumerate(result.students):
        student.save(iteration_checkpoint(args.out, k), kind="dagger")
    if args.save_demos is not None:
        save_demonstrations(result.demonstrations, args.save_demos)
    log = {
        "scenario": scenario.name,
        "checkpoint": str(args.out),
        "validation_seeds": args.validation_seeds,
        "kept_iteration": kept,
        "expert": expert,
        "iterations": list(result.log),
        "seconds": time.perf_counter() - start,
    }
    write_text_atomic(args.out.with_suffix(".json"), json.dumps(log, indent=2) + "\n")
    write_text_atomic(args.out.with_suffix(".md"), markdown_table(log))
    return log


def markdown_table(log: dict[str, Any]) -> str:
    """The per-iteration log as a markdown table, the expert's row first."""
    rows = list(log["iterations"])
    if log["expert"] is not None:
        rows.insert(0, {"iteration": "NMPFC (expert)", **log["expert"]})
    lines = [
        f"DAgger on {log['scenario']}, validation seeds {_seed_range(log['validation_seeds'])};"
        f" kept: iteration {log['kept_iteration']}",
        "",
        "| " + " | ".join(TABLE_COLUMNS) + " |",
        "|" + "---|" * len(TABLE_COLUMNS),
    ]
    for row in rows:
        lines.append("| " + " | ".join(_cell(row.get(column)) for column in TABLE_COLUMNS) + " |")
    return "\n".join(lines) + "\n"


def iteration_checkpoint(out: Path, iteration: int) -> Path:
    """Where every iteration's student is written: ``<out stem>_iterations/iteration_<k>.pt``."""
    return out.with_name(f"{out.stem}_iterations") / f"iteration_{iteration}.pt"


def best_iteration(log: Sequence[dict[str, Any]]) -> int:
    """The iteration with the highest validation success rate; ties: fewer episodes with
    contact, then the later iteration (trained on more data)."""
    return max(
        range(len(log)),
        key=lambda i: (log[i]["success_rate"], -log[i]["episodes_with_contact"], i),
    )


def _seed_range(seeds: list[int]) -> str:
    if not seeds:
        return "none"
    return f"{seeds[0]}..{seeds[-1]}" if len(seeds) > 1 else str(seeds[0])


def _cell(value: Any) -> str:
    if value is None:
        return ""
    if isinstance(value, float):
        return f"{value:.3g}"
    return str(value)
