"""Environment step rate against mpe2's simple_spread_v3, and memory over a long run.

Prints figures; asserts nothing. Run with ``make bench`` or
``python benchmarks/bench_env.py --steps 5000 --memory-steps 100000``.
"""

from __future__ import annotations

import gc
import os
import time
import tracemalloc
from dataclasses import dataclass
from typing import Any

import numpy as np
import tyro


@dataclass(frozen=True)
class Args:
    steps: int = 5000
    """Steps timed per environment."""
    repeats: int = 3
    """Timing repeats; the best is reported (the least disturbed by other load)."""
    memory_steps: int = 100_000
    """Length of the memory run (0 skips it)."""
    seed: int = 0


def _rss_mib() -> float:
    with open(f"/proc/{os.getpid()}/statm") as f:
        pages = int(f.read().split()[1])
    return pages * os.sysconf("SC_PAGE_SIZE") / 2**20


def _step_rate(env: Any, steps: int, seed: int) -> float:
    """Steps per second under uniform random actions inside each env's own action box."""
    rng = np.random.default_rng(seed)
    env.reset(seed=seed)
    space = env.action_space(env.possible_agents[0])
    low, high = space.low.astype(np.float64), space.high.astype(np.float64)
    start = time.perf_counter()
    for _ in range(steps):
        if not env.agents:
            env.reset()
        env.step({a: rng.uniform(low, high).astype(np.float32) for a in env.agents})
    return steps / (time.perf_counter() - start)


def _mpe2_env() -> Any:
    from mpe2 import simple_spread_v3

    return simple_spread_v3.parallel_env(N=3, continuous_actions=True, max_cycles=10**9)


def main(args: Args) -> dict[str, float]:
    from envs import target_tracking_v3

    results: dict[str, float] = {}
    makers = {
        "mpe2 simple_spread_v3 (N=3, continuous)": _mpe2_env,
        "paper_wall (2 robots)": lambda: target_tracking_v3.parallel_env(scenario="paper_wall"),
        "open_field (3 robots)": lambda: target_tracking_v3.parallel_env(scenario="open_field"),
    }
    print(f"env steps per second, random actions, best of {args.repeats} x {args.steps} steps")
    for name, make in makers.items():
        env = make()
        rate = max(_step_rate(env, args.steps, args.seed) for _ in range(args.repeats))
        results[name] = rate
        print(f"  {name:42s} {rate:10.0f} steps/s")
    reference = results["mpe2 simple_spread_v3 (N=3, continuous)"]
    for name in list(makers)[1:]:
        print(f"  ratio {name} / mpe2: {results[name] / reference:.2f}x (target >= 2x)")

    if args.memory_steps > 0:
        env = target_tracking_v3.parallel_env(scenario="open_field")
        rng = np.random.default_rng(args.seed)
        env.reset(seed=args.seed)
        tracemalloc.start()
        checkpoints = np.linspace(0, args.memory_steps, 11).astype(int)[1:]
        print(f"memory over {args.memory_steps} steps of open_field (auto-reset every 750 steps)")
        print(f"  {'step':>8s} {'RSS MiB':>9s} {'traced MiB':>11s}")
        first_rss = first_traced = 0.0
        for step in range(1, args.memory_steps + 1):
            if not env.agents:
                env.reset()
            env.step({a: rng.uniform(-1.0, 1.0, 3).astype(np.float32) for a in env.agents})
            if step in checkpoints:
                gc.collect()
                rss, traced = _rss_mib(), tracemalloc.get_traced_memory()[0] / 2**20
                if step == checkpoints[0]:
                    first_rss, first_traced = rss, traced
                print(f"  {step:8d} {rss:9.1f} {traced:11.2f}")
        tracemalloc.stop()
        results["rss_growth_mib"] = rss - first_rss
        results["traced_growth_mib"] = traced - first_traced
        print(
            f"  growth from step {checkpoints[0]} to {args.memory_steps}: RSS "
            f"{rss - first_rss:+.1f} MiB, traced Python heap {traced - first_traced:+.2f} MiB"
        )
    return results


if __name__ == "__main__":
    main(tyro.cli(Args))
