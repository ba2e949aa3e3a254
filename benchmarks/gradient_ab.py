"""The NMPFC on central differences against the analytic gradient (``NMPFCConfig.gradient``).

``python benchmarks/gradient_ab.py --episodes 10 --out runs/gradient_ab.json`` evaluates the
expert with each gradient on the same validation episodes of each row (seeds from 5e8, 0.3 m
start jitter), with the harness of ``python -m train evaluate``, and prints one line per row and
mode: success, contact episodes, covariance efficiency, path at rest, convergence and the time
per action. The README's "The analytic gradient: A/B" is one run of it.
"""

from __future__ import annotations

import argparse
import json
import time
from collections.abc import Callable
from dataclasses import replace
from pathlib import Path
from typing import Any

from baselines import registry
from controllers.nmpfc import NMPFC
from controllers.nmpfc.config import GRADIENTS
from envs import EVALUATION_START_JITTER_M
from envs.files import write_text_atomic
from train.evaluation import EvaluateArgs, evaluate

ROWS: tuple[tuple[str, int | None], ...] = (
    ("paper_wall", None),
    ("open_field", None),
    ("moving_target", None),
    ("team_of_n", 4),
    ("cluttered", None),
    ("u_trap", None),
    ("team_of_n", 6),
)


def _builder(mode: str) -> Callable[[Any, int], NMPFC]:
    """The registry's ``nmpfc`` entry with the gradient ``mode``."""
    return lambda env, i: NMPFC.from_env(env, gradient=mode)


def main(args: argparse.Namespace) -> list[dict[str, Any]]:
    unknown = sorted(set(args.rows) - {scenario for scenario, _ in ROWS})
    if unknown:
        raise ValueError(f"--rows: unknown scenario(s) {unknown}; rows: {ROWS}")
    results: list[dict[str, Any]] = []
    nominal = registry.NAMED_POLICIES["nmpfc"]
    try:
        for scenario, n_robots in ROWS:
            if args.rows and scenario not in args.rows:
                continue
            for mode in GRADIENTS:
                registry.NAMED_POLICIES["nmpfc"] = replace(nominal, build=_builder(mode))
                start = time.perf_counter()
                result = evaluate(
                    EvaluateArgs(
                        policy="nmpfc",
                        scenario=scenario,
                        n_robots=n_robots,
                        start_jitter_m=EVALUATION_START_JITTER_M,
                        episodes=args.episodes,
                        seed=args.seed,
                        progress=False,
                    )
                )
                result["gradient"], result["wall_s"] = mode, time.perf_counter() - start
                results.append(result)
                rest = result["path_at_rest_m"]
                print(
                    f"{scenario} N={n_robots} {mode}: success {result['success_rate']:.2f}, "
                    f"contact episodes {result['episodes_with_contact']}, efficiency "
                    f"{result['cov_efficiency']['mean']:.3f}, path at rest {rest['mean']:.2f} / "
                    f"{rest['max']:.2f} m, converge median "
                    f"{result['time_to_converge_s']['median']} s, action "
                    f"{result['action_time_ms']['median']:.2f} ms, missed {result['missed']}",
                    flush=True,
                )
                if args.out is not None:
                    write_text_atomic(args.out, json.dumps(results, indent=1, default=str))
    finally:
        registry.NAMED_POLICIES["nmpfc"] = nominal
    return results


if __name__ == "__main__":
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--episodes", type=int, default=10)
    parser.add_argument("--seed", type=int, default=500_000_000, help="validation seeds")
    parser.add_argument("--out", type=Path, default=None, help="JSON of every row")
    parser.add_argument("--rows", nargs="*", default=(), help="scenarios to run (default: all)")
    main(parser.parse_args())
