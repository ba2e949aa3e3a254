"""BenchMARL's MAPPO (critic on ``env.state()``) on a scenario, through the shipped task.

    .venv-marl/bin/python benchmarks/benchmarl_mappo.py --scenario open_field --frames 10000

Prints the frames collected, the wall time and the mean episode return of the collected
batches (BenchMARL's ``collection/reward/episode_reward_mean`` in its CSV log), first and
last. A short run shows that MAPPO runs on the task with no user code; it is not a learning
result (see the learned benchmark for those). Needs the ``marl`` extra (``make setup-marl``).
"""

from __future__ import annotations

import csv
import time
from dataclasses import dataclass
from pathlib import Path

import tyro


@dataclass(frozen=True, kw_only=True)
class MappoArgs:
    """A short BenchMARL MAPPO run on one scenario."""

    scenario: str = "open_field"
    """A registered scenario name."""
    frames: int = 10_000
    """Environment steps to collect (BenchMARL's ``max_n_frames``)."""
    frames_per_batch: int = 2_000
    """Environment steps per PPO iteration."""
    max_cycles: int = 250
    """Episode length in steps (10 s at 25 Hz)."""
    minibatch_size: int = 400
    """PPO minibatch size (environment steps)."""
    minibatch_iters: int = 10
    """Minibatches per iteration."""
    torch_threads: int | None = None
    """torch's intra-op threads; None keeps torch's default (one per core)."""
    seed: int = 0
    out: Path = Path("runs/benchmarl")
    """BenchMARL's save folder (CSV logs)."""

    def __post_init__(self) -> None:
        for name in ("frames", "frames_per_batch", "max_cycles", "minibatch_size"):
            if getattr(self, name) < 1:
                raise ValueError(f"MappoArgs.{name} must be at least 1")
        if self.torch_threads is not None and self.torch_threads < 1:
            raise ValueError("MappoArgs.torch_threads must be at least 1 or None")
        if self.frames % self.frames_per_batch:
            raise ValueError("MappoArgs.frames must be a multiple of frames_per_batch")


@dataclass(frozen=True)
class MappoResult:
    frames: int
    seconds: float
    episode_reward_mean_first: float | None
    episode_reward_mean_last: float | None


def main(args: MappoArgs) -> MappoResult:
    from baselines.benchmarl import TargetTrackingTask, mappo_experiment

    if args.torch_threads is not None:
        import torch

        torch.set_num_threads(args.torch_threads)
    args.out.mkdir(parents=True, exist_ok=True)
    experiment = mappo_experiment(
        TargetTrackingTask.of(args.scenario, max_cycles=args.max_cycles),
        frames=args.frames,
        frames_per_batch=args.frames_per_batch,
        minibatch_size=args.minibatch_size,
        minibatch_iters=args.minibatch_iters,
        save_folder=args.out.resolve(),
        loggers=["csv"],
        seed=args.seed,
    )
    start = time.perf_counter()
    experiment.run()
    seconds = time.perf_counter() - start
    rewards = _logged(Path(experiment.folder_name), "collection_reward_episode_reward_mean")
    return MappoResult(
        frames=experiment.total_frames,
        seconds=seconds,
        episode_reward_mean_first=rewards[0] if rewards else None,
        episode_reward_mean_last=rewards[-1] if rewards else None,
    )


def _logged(folder: Path, name: str) -> list[float]:
    """The values of one scalar in BenchMARL's CSV logs under ``folder``, in step order."""
    values: list[float] = []
    for path in sorted(folder.rglob(f"{name}.csv")):
        with path.open() as handle:
            values += [float(row[1]) for row in csv.reader(handle) if len(row) >= 2]
    return values


def _rounded(value: float | None) -> str:
    return "none" if value is None else f"{value:.1f}"


if __name__ == "__main__":
    cli_args = tyro.cli(MappoArgs)
    result = main(cli_args)
    print(
        f"{cli_args.scenario}: MAPPO {result.frames} frames in {result.seconds:.1f} s; "
        f"episode reward mean, first batch {_rounded(result.episode_reward_mean_first)}, "
        f"last batch {_rounded(result.episode_reward_mean_last)}"
    )
