"""DAgger: ``python -m train dagger --scenario paper_wall --iterations 5 --out dagger.pt``.

Runs :func:`baselines.run_dagger` and measures every iteration's student on held-out seeds with
the evaluation harness (:func:`train.evaluation.run_episode`, :mod:`train.metrics`), the NMPFC
on the same seeds as the reference. Writes the last student's checkpoint and the log next to it
(``dagger.json``, ``dagger.md``).
"""

from __future__ import annotations

import json
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Annotated, Any

import tyro

from baselines import DAggerConfig, load_demonstrations, run_dagger, save_demonstrations
from baselines.dagger import SEED_STRIDE
from controllers import NMPFC, Controller
from envs import EnvConfig, ObservationLayout, Scenario, target_tracking_v0
from train.evaluation import run_episode
from train.metrics import ConvergenceCriteria, aggregate, summarise
from train.scenario_options import ScenarioOptions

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
class DAggerArgs(ScenarioOptions):
    """Train a policy with DAgger, the NMPFC as the expert."""

    demos: Path | None = None
    """Iteration 0's data (``python -m train collect``) instead of fresh expert rollouts."""
    out: Path = Path("runs/dagger.pt")
    """Checkpoint of the last student; the log is written next to it (.json, .md)."""
    eval_episodes: int = 5
    """Held-out episodes on which every student is measured (0: no measurement)."""
    eval_seed: int = 1_000_000_000
    """Held-out episode k is reset with seed ``eval_seed + k`` (apart from training seeds)."""
    evaluate_expert: bool = True
    """Measure the NMPFC on the held-out seeds too, as the reference."""
    save_demos: Path | None = None
    """Also write the aggregated data set here."""
    tensorboard: Path | None = None
    """TensorBoard log directory (none by default)."""
    progress: bool = True
    """Show progress bars."""
    criteria: ConvergenceCriteria = field(default_factory=ConvergenceCriteria)
    dagger: Annotated[DAggerConfig, tyro.conf.arg(name="")] = field(default_factory=DAggerConfig)

    def __post_init__(self) -> None:
        if self.eval_episodes < 0:
            raise ValueError(f"DAggerArgs.eval_episodes must be >= 0, got {self.eval_episodes}")
        config = self.dagger
        training = set(range(config.seed, config.seed + config.expert_episodes))
        for iteration in range(1, config.iterations + 1):
            base = config.seed + iteration * SEED_STRIDE
            training.update(range(base, base + config.episodes_per_iteration))
        if training & set(self.held_out_seeds):
            raise ValueError("DAggerArgs.eval_seed: the held-out seeds overlap the training seeds")

    @property
    def held_out_seeds(self) -> list[int]:
        return [self.eval_seed + k for k in range(self.eval_episodes)]


def held_out_measure(
    scenario: Scenario,
    env_config: EnvConfig,
    seeds: list[int],
    criteria: ConvergenceCriteria,
) -> Callable[[Controller | dict[str, Controller]], dict[str, Any]]:
    """A function measuring a policy on ``seeds`` with the evaluation harness.

    The function takes one controller per agent, or one controller shared by every agent.
    """
    env = target_tracking_v0.parallel_env(scenario=scenario, config=env_config)
    desired_distance_m = env_config.reward.cost.desired_distance_m

    def measure(policy: Controller | dict[str, Controller]) -> dict[str, Any]:
        controllers = (
            policy if isinstance(policy, dict) else dict.fromkeys(env.possible_agents, policy)
        )
        summaries, action_times = [], []
        for seed in seeds:
            record = run_episode(env, controllers, seed)
            summaries.append(summarise(record, desired_distance_m, criteria))
            action_times.extend(record.action_time_s)
        result = aggregate(summaries, action_times)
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


def dagger(args: DAggerArgs) -> dict[str, Any]:
    """Run DAgger, write the checkpoint and the log, and return the log."""
    start = time.perf_counter()
    scenario = args.build_scenario()
    layout = ObservationLayout(args.env.max_team_size, args.env.max_obstacles_observed)
    demonstrations = None if args.demos is None else load_demonstrations(args.demos, layout)
    expert: dict[str, Any] | None = None
    measure = None
    if args.eval_episodes:
        measure = held_out_measure(scenario, args.env, args.held_out_seeds, args.criteria)
        if args.evaluate_expert:
            env = target_tracking_v0.parallel_env(scenario=scenario, config=args.env)
            # One NMPFC per robot: each keeps its own warm start.
            expert = measure({agent: NMPFC.from_env(env) for agent in env.possible_agents})
    result = run_dagger(
        scenario,
        args.env,
        args.dagger,
        demonstrations=demonstrations,
        evaluate=measure,
        tensorboard_dir=args.tensorboard,
        progress=args.progress,
    )
    result.policy.save(args.out, kind="dagger")
    if args.save_demos is not None:
        save_demonstrations(result.demonstrations, args.save_demos)
    log = {
        "scenario": scenario.name,
        "checkpoint": str(args.out),
        "held_out_seeds": args.held_out_seeds,
        "expert": expert,
        "iterations": list(result.log),
        "seconds": time.perf_counter() - start,
    }
    args.out.with_suffix(".json").write_text(json.dumps(log, indent=2) + "\n")
    args.out.with_suffix(".md").write_text(markdown_table(log))
    return log


def markdown_table(log: dict[str, Any]) -> str:
    """The per-iteration log as a markdown table, the expert's row first."""
    rows = list(log["iterations"])
    if log["expert"] is not None:
        rows.insert(0, {"iteration": "NMPFC (expert)", **log["expert"]})
    lines = [
        f"DAgger on {log['scenario']}, held-out seeds {log['held_out_seeds']}",
        "",
        "| " + " | ".join(TABLE_COLUMNS) + " |",
        "|" + "---|" * len(TABLE_COLUMNS),
    ]
    for row in rows:
        lines.append("| " + " | ".join(_cell(row.get(column)) for column in TABLE_COLUMNS) + " |")
    return "\n".join(lines) + "\n"


def _cell(value: Any) -> str:
    if value is None:
        return ""
    if isinstance(value, float):
        return f"{value:.3g}"
    return str(value)
