"""MAPPO and IPPO: ``python -m train mappo --scenario open_field``, with a learning curve.

Trains :func:`baselines.mappo.train_mappo` (``--mappo.critic-input observation`` for IPPO),
evaluates the actor on *validation* seeds (from 5e8, never the benchmark's held-out seeds) every
``--eval-every`` robot-steps, and writes the actor as a ``.pt`` student (playable by ``python -m
train evaluate --policy FILE``), the learning curve as ``<curves>.csv`` and ``<curves>.png``
(success rate, mean return and episodes with contact against robot-steps), the iteration
log as ``<curves>_iterations.csv``, and every evaluated actor in ``<curves>_checkpoints/``
(named by its robot-steps). ``--out`` holds, by default (``--keep best``), the trained actor
with the best validation success, as DAgger keeps its best iteration; ``--keep last`` writes the
final actor.
"""

from __future__ import annotations

import csv
import math
import shutil
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Annotated, Any, Literal

import tyro

from baselines import LearnedPolicy
from baselines.mappo import IterationStats, MAPPOConfig, train_mappo
from envs import ObservationLayout
from envs.files import check_output_file, replace_atomically
from envs.validation import require_integers
from train.dagger import VALIDATION_SEED, best_iteration, seeds_measure
from train.metrics import ConvergenceCriteria
from train.scenario_options import ScenarioOptions

CURVE_COLUMNS = (
    "robot_steps",
    "wall_time_s",
    "success_rate",
    "episodes_with_contact_share",
    "mean_return",
    "distance_error_m",
)


@dataclass(frozen=True, kw_only=True)
class MAPPOArgs(ScenarioOptions):
    """Train a shared actor with MAPPO (critic on env.state()) or IPPO (critic on the
    observation), with a learning curve on validation seeds."""

    out: Path = Path("runs/mappo.pt")
    """The trained actor (a .pt student)."""
    curves: Path | None = None
    """Write the learning curve to this path with .csv and .png (and _iterations.csv); default:
    beside ``out``, named ``curves_<scenario>``."""
    init_from: Path | None = None
    """A BC or DAgger checkpoint (.pt) to start the actor from."""
    keep: Literal["best", "last"] = "best"
    """The actor written to ``out``: ``best``, of the actors evaluated after training began
    (never the starting one, so a run from a student keeps what RL made of it), the one with
    the highest validation success (ties: fewer episodes with contact, then the later one);
    ``last``, the final actor. Every evaluated actor stays in ``<curves>_checkpoints/``."""
    eval_every: int = 250_000
    """Evaluate on validation seeds every this many robot-steps (and at the start and end)."""
    eval_episodes: int = 20
    """Validation episodes per evaluation."""
    eval_seed: int = VALIDATION_SEED
    """Reset seed of the first validation episode."""
    torch_threads: int = 1
    """torch threads while training (one is fastest for these small networks)."""
    progress: bool = True
    """Show a progress bar."""
    mappo: Annotated[MAPPOConfig, tyro.conf.arg(name="mappo")] = field(default_factory=MAPPOConfig)

    def __post_init__(self) -> None:
        require_integers(self, ("eval_every", "eval_episodes", "torch_threads"), 1)
        require_integers(self, ("eval_seed",), 0)
        if self.out.suffix != ".pt":
            raise ValueError(f"MAPPOArgs.out must be a .pt file, got {self.out}")
        if self.keep not in ("best", "last"):
            raise ValueError(f"MAPPOArgs.keep must be 'best' or 'last', got {self.keep!r}")


def mappo(args: MAPPOArgs) -> dict[str, Any]:
    """Train, write the actor and the curves, and return a summary."""
    import torch

    start = time.perf_counter()
    scenario = args.build_scenario()
    curves = args.curves or args.out.with_name(f"curves_{scenario.name}")
    check_output_file(args.out, "--out")
    check_output_file(curves.with_suffix(".csv"), "--curves")
    layout = ObservationLayout(args.env.max_team_size, args.env.max_obstacles_observed)
    init = None if args.init_from is None else LearnedPolicy.load(args.init_from, layout)
    seeds = list(range(args.eval_seed, args.eval_seed + args.eval_episodes))
    measure = seeds_measure(scenario, args.env, seeds, ConvergenceCriteria())

    checkpoints = curves.with_name(f"{curves.name}_checkpoints")

    def evaluate(student: LearnedPolicy) -> dict[str, Any]:
        # Every evaluated actor is kept, so that a long run stopped early keeps its students
        # and one can be chosen by its validation score.
        checkpoints.mkdir(parents=True, exist_ok=True)
        student.save(
            checkpoints / f"{student.metadata['robot_steps']:010d}.pt", kind=args.mappo.algorithm
        )
        metrics = measure(student)
        evaluation = {
            "wall_time_s": time.perf_counter() - start,
            "success_rate": float(metrics["success_rate"]),
            "episodes_with_contact_share": int(metrics["episodes_with_contact"]) / len(seeds),
            "distance_error_m": metrics["distance_error_m"],
        }
        so_far.append({"robot_steps": student.metadata["robot_steps"], **evaluation})
        write_curves(so_far)
        return evaluation

    def write_curves(evaluations: list[dict[str, Any]]) -> list[dict[str, Any]]:
        # Rewritten at every evaluation: a long run stopped early keeps its curve.
        rows = _with_training_returns(evaluations, iterations)
        _write_csv(curves.with_suffix(".csv"), CURVE_COLUMNS, rows)
        _write_csv(
            curves.with_name(f"{curves.name}_iterations.csv"),
            tuple(IterationStats.__dataclass_fields__),
            [vars(stats) for stats in iterations],
        )
        _plot_curves(curves.with_suffix(".png"), rows, f"{args.mappo.algorithm} on {scenario.name}")
        return rows

    so_far: list[dict[str, Any]] = []
    iterations: list[IterationStats] = []
    threads = torch.get_num_threads()
    torch.set_num_threads(args.torch_threads)
    try:
        result = train_mappo(
            scenario,
            args.env,
            args.mappo,
            init_from=init,
            evaluate=evaluate,
            evaluate_every_robot_steps=args.eval_every,
            progress=args.progress,
            log=iterations.append,
        )
    finally:
        torch.set_num_threads(threads)
    final = write_curves(result.evaluations)[-1]
    kept = kept_evaluation(result.evaluations, args.keep)
    if kept is result.evaluations[-1]:
        result.policy.save(args.out, kind=args.mappo.algorithm)
    else:
        # The evaluated actor's own file, byte for byte.
        source = checkpoints / f"{kept['robot_steps']:010d}.pt"
        replace_atomically(args.out, lambda temporary: shutil.copyfile(source, temporary))
    return {
        "out": str(args.out),
        "curves": str(curves.with_suffix(".csv")),
        "algorithm": args.mappo.algorithm,
        "robot_steps": result.policy.metadata["robot_steps"],
        "final_validation_success_rate": final["success_rate"],
        "final_validation_episodes_with_contact_share": final["episodes_with_contact_share"],
        "keep": args.keep,
        "kept_robot_steps": kept["robot_steps"],
        "kept_validation_success_rate": kept["success_rate"],
        "kept_validation_episodes_with_contact_share": kept["episodes_with_contact_share"],
        "seconds": time.perf_counter() - start,
    }


def kept_evaluation(
    evaluations: list[dict[str, Any]], keep: Literal["best", "last"]
) -> dict[str, Any]:
    """The evaluation whose actor ``--keep`` writes: the last one, or the best of those after
    the start by :func:`train.dagger.best_iteration`'s order (validation success, then fewer
    episodes with contact, then the later one)."""
    trained = [e for e in evaluations if e["robot_steps"] > 0]  # the last one always is
    if keep == "last":
        return trained[-1]
    rows = [
        {
            "success_rate": e["success_rate"],
            "episodes_with_contact": e["episodes_with_contact_share"],
        }
        for e in trained
    ]
    return trained[best_iteration(rows)]


def _with_training_returns(
    evaluations: list[dict[str, Any]], iterations: list[IterationStats]
) -> list[dict[str, Any]]:
    """Each evaluation with the mean return of the training episodes that ended since the
    previous one (the return of the exploring policy, per robot)."""
    rows = []
    previous = -1
    for evaluation in evaluations:
        steps = evaluation["robot_steps"]
        window = [
            s.mean_episode_return
            for s in iterations
            if previous < s.robot_steps <= steps and not math.isnan(s.mean_episode_return)
        ]
        rows.append(
            {**evaluation, "mean_return": sum(window) / len(window) if window else math.nan}
        )
        previous = steps
    return rows


def _write_csv(path: Path, columns: tuple[str, ...], rows: list[dict[str, Any]]) -> None:
    def write(temporary: Path) -> None:
        with open(temporary, "w", newline="") as handle:
            writer = csv.DictWriter(handle, fieldnames=list(columns), extrasaction="ignore")
            writer.writeheader()
            writer.writerows(rows)

    replace_atomically(path, write)


def _plot_curves(path: Path, rows: list[dict[str, Any]], title: str) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    steps = [row["robot_steps"] / 1e6 for row in rows]
    figure, axes = plt.subplots(1, 3, figsize=(13, 3.6), constrained_layout=True)
    axes[0].plot(steps, [100 * row["success_rate"] for row in rows], marker="o")
    axes[0].set_ylabel("validation success (%)")
    axes[0].set_ylim(-5, 105)
    axes[1].plot(steps, [row["mean_return"] for row in rows], marker="o")
    axes[1].set_ylabel("training return per robot")
    axes[2].plot(steps, [100 * row["episodes_with_contact_share"] for row in rows], marker="o")
    axes[2].set_ylabel("validation episodes with contact (%)")
    axes[2].set_ylim(-5, 105)
    for axis in axes:
        axis.set_xlabel("robot-steps (millions)")
        axis.grid(alpha=0.3)
    figure.suptitle(title)
    try:
        replace_atomically(path, lambda temporary: figure.savefig(temporary, dpi=110))
    finally:
        plt.close(figure)
