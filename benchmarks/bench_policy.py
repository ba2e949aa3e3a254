"""Benchmark of acting: the NMPFC expert against learned policies, on the same observations.

Plays one ``paper_wall`` episode with the NMPFC to get a stream of real observations, then times,
one observation at a time on one core, ``predict`` of

- the NMPFC (one instance per robot, warm-started along the episode, as in an evaluation);
- fresh :class:`baselines.LearnedPolicy` networks of several shapes (the compiled mean);
- the same networks through torch (SB3's ``get_distribution``), for comparison;
- any checkpoints given with ``--policy``.

Prints the median and p95 (microseconds) and the expert's median over each policy's median (the
issue asks for at least 50x). Figures are printed, never asserted. Run:
``.venv/bin/python benchmarks/bench_policy.py [--steps 400] [--policy runs/x/dagger.pt]``.
"""

from __future__ import annotations

import argparse
import time
from collections.abc import Callable
from pathlib import Path

import numpy as np
import torch
from numpy.typing import NDArray

from baselines import LearnedPolicy, PolicyArchitecture, load_policy
from baselines.policy import action_gaussian, build_policy
from controllers import NMPFC
from envs import target_tracking_v3

TARGET_RATIO = 50.0
SHAPES = (((64, 64), "tanh"), ((128, 128), "tanh"), ((256, 256), "tanh"), ((256, 256), "relu"))


def expert_stream(steps: int) -> list[dict[str, NDArray[np.float32]]]:
    """Per-agent observations of the first ``steps`` steps of an NMPFC episode on paper_wall."""
    env = target_tracking_v3.parallel_env(scenario="paper_wall")
    experts = {agent: NMPFC.from_env(env) for agent in env.possible_agents}
    observations, _ = env.reset(seed=0)
    stream = []
    for _ in range(steps):
        stream.append(observations)
        actions = {a: experts[a].predict(o)[0] for a, o in observations.items()}
        observations, *_ = env.step(actions)
        if not env.agents:
            break
    return stream


def time_calls(calls: list[Callable[[], object]], repeats: int) -> NDArray[np.float64]:
    """Seconds of each call, ``repeats`` passes over ``calls`` (the first pass warms up)."""
    for call in calls:
        call()
    times = []
    for _ in range(repeats):
        for call in calls:
            start = time.perf_counter()
            call()
            times.append(time.perf_counter() - start)
    return np.asarray(times)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--steps", type=int, default=400, help="episode steps observed")
    parser.add_argument("--repeats", type=int, default=5, help="passes over the stream")
    parser.add_argument("--policy", type=Path, action="append", default=[], help="checkpoint")
    args = parser.parse_args()
    torch.set_num_threads(1)
    stream = expert_stream(args.steps)
    env = target_tracking_v3.parallel_env(scenario="paper_wall")
    agents = env.possible_agents

    def expert_times() -> NDArray[np.float64]:
        # Warm starts follow the episode, as in a real run: one pass, in order, per repeat.
        times = []
        for _ in range(args.repeats):
            experts = {agent: NMPFC.from_env(env) for agent in agents}
            for observations in stream:
                for agent, obs in observations.items():
                    start = time.perf_counter()
                    experts[agent].predict(obs)
                    times.append(time.perf_counter() - start)
        return np.asarray(times)

    observations = [obs for step in stream for obs in step.values()]
    rows: list[tuple[str, NDArray[np.float64]]] = [("NMPFC expert", expert_times())]
    for hidden, activation in SHAPES:
        architecture = PolicyArchitecture(hidden_sizes=hidden, activation=activation)
        policy = LearnedPolicy(build_policy(env.layout, architecture), env.layout, architecture)
        name = f"{activation} {'x'.join(map(str, hidden))}"
        calls = [lambda o=o, p=policy: p.predict(o) for o in observations]
        rows.append((f"learned {name}, compiled", time_calls(calls, args.repeats)))

        def through_torch(o: NDArray[np.float32], network=policy.policy) -> object:
            with torch.no_grad():
                return action_gaussian(network, torch.as_tensor(o[None])).mean.numpy()

        calls = [lambda o=o: through_torch(o) for o in observations]
        rows.append((f"learned {name}, torch", time_calls(calls, args.repeats)))
    for path in args.policy:
        loaded = load_policy(path, env)
        calls = [lambda o=o, p=loaded: p.predict(o) for o in observations]
        rows.append((str(path), time_calls(calls, args.repeats)))

    expert_median = float(np.median(rows[0][1]))
    print(f"acting on {len(observations)} paper_wall observations x {args.repeats}, one core")
    print(f"  {'policy':<40} {'median us':>10} {'p95 us':>10} {'expert/this':>12}")
    for name, times in rows:
        median, p95 = np.median(times) * 1e6, np.percentile(times, 95) * 1e6
        ratio = expert_median / np.median(times)
        print(f"  {name:<40} {median:>10.1f} {p95:>10.1f} {ratio:>11.1f}x")
    print(f"  target: expert/learned >= {TARGET_RATIO:.0f}x")


if __name__ == "__main__":
    main()
