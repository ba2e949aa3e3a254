"""Benchmark of expert-data collection: transitions per second, in this process and on Ray.

Collects the same episodes (``train collect``'s work: NMPFC-labelled robot-steps) three ways:
in this process (the local backend), and as Ray tasks on a local Ray of 1 and of 2 CPUs (one
task per ``num_envs`` episodes). It prints, for each, expert transitions (labelled robot-steps)
per second, and checks that every backend gave the same rows. For the Ray runs it also prints
what limits scaling on a cluster:

- Ray start-up and the workers' first task (process start, imports, numba cache load), paid
  once per worker;
- the per-task overhead, from a burst of empty tasks;
- the data each task sends back (bytes per transition, and the rate into the driver).

Figures are printed, never asserted. Run ``make bench-ray`` or
``.venv-ray/bin/python benchmarks/bench_ray.py [--episodes 32] [--time-limit-s 10] [--cpus 1 2]``.
"""

from __future__ import annotations

import argparse
import time

import numpy as np

from baselines import Demonstrations, roll_out
from envs import EVALUATION_START_JITTER_M, EnvConfig, get_scenario
from train.backends import BackendOptions, run_jobs
from train.collect import roll_out_on


def _nothing(setup: None, job: int) -> int:
    return job


ROW_ARRAYS = (
    "observations", "actions", "expert_executed", "episode", "seed", "scenario", "agent", "step",
    "iteration", "cost_terms",
)  # fmt: skip
"""Every per-row array of :class:`baselines.Demonstrations` (what a task sends back)."""


def _bytes_per_row(demos: Demonstrations) -> float:
    return sum(getattr(demos, name).nbytes for name in ROW_ARRAYS) / len(demos)


def _same_rows(first: Demonstrations, second: Demonstrations) -> bool:
    names = ("observations", "actions", "episode", "seed", "agent", "step", "cost_terms")
    return all(np.array_equal(getattr(first, n), getattr(second, n)) for n in names)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--scenario", default="paper_wall")
    parser.add_argument("--episodes", type=int, default=32)
    parser.add_argument("--time-limit-s", type=float, default=10.0)
    parser.add_argument("--num-envs", type=int, default=4, help="episodes per task")
    parser.add_argument("--cpus", type=int, nargs="+", default=[1, 2])
    parser.add_argument("--empty-tasks", type=int, default=400)
    args = parser.parse_args()

    import ray

    scenario = get_scenario(
        args.scenario, time_limit_s=args.time_limit_s, start_jitter_m=EVALUATION_START_JITTER_M
    )
    config = EnvConfig()
    seeds = list(range(args.episodes))
    # Compile or load the kernels before anything is timed.
    roll_out(scenario, config, [0], num_envs=1)
    start = time.perf_counter()
    reference = roll_out(scenario, config, seeds, num_envs=args.num_envs)
    local_s = time.perf_counter() - start
    rows = len(reference)
    print(
        f"{args.episodes} episodes of {args.time_limit_s:g} s on {scenario.name}, "
        f"{args.num_envs} per task: {rows} transitions, "
        f"{_bytes_per_row(reference):.0f} bytes each"
    )
    print(f"{'backend':<16}{'transitions/s':>15}{'speed-up':>10}{'same rows':>11}")
    print(f"{'local':<16}{rows / local_s:>15,.0f}{1.0:>10.2f}{'-':>11}")
    notes = []
    for cpus in args.cpus:
        start = time.perf_counter()
        ray.init(num_cpus=cpus, include_dashboard=False, logging_level="ERROR")
        started_s = time.perf_counter() - start
        options = BackendOptions(backend="ray")
        start = time.perf_counter()
        # One short episode per CPU starts the workers (imports, kernels from the cache).
        roll_out_on(options, scenario, config, list(range(cpus)), num_envs=1)
        warm_s = time.perf_counter() - start
        start = time.perf_counter()
        demos = roll_out_on(options, scenario, config, seeds, num_envs=args.num_envs)
        ray_s = time.perf_counter() - start
        start = time.perf_counter()
        run_jobs(_nothing, None, list(range(args.empty_tasks)), options)
        per_task_ms = (time.perf_counter() - start) / args.empty_tasks * 1e3
        ray.shutdown()
        rate = len(demos) / ray_s
        same = "yes" if _same_rows(demos, reference) else "NO"
        print(f"{f'ray, {cpus} CPU':<16}{rate:>15,.0f}{local_s / ray_s:>10.2f}{same:>11}")
        tasks = -(-args.episodes // args.num_envs)
        notes.append(
            f"ray, {cpus} CPU: start {started_s:.1f} s, first tasks {warm_s:.1f} s; "
            f"{tasks} tasks of {ray_s / tasks * cpus:.2f} s each; empty task "
            f"{per_task_ms:.2f} ms; into the driver "
            f"{rate * _bytes_per_row(demos) / 1e6:.2f} MB/s"
        )
    print()
    print("\n".join(notes))


if __name__ == "__main__":
    main()
