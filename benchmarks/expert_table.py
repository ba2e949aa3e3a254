"""The NMPFC expert (and the APF baseline) on the project's scenarios: the README's results table.

``python benchmarks/expert_table.py --episodes 20 --out runs/expert`` evaluates every policy on
every scenario row with the same harness as ``python -m train evaluate`` and writes
``expert_table.md`` and ``expert_table.json``. Robot starts are perturbed by up to
``--start-jitter-m`` (0.3 m), so every episode differs.
"""

from __future__ import annotations

import json
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import tyro

from envs.files import check_output_dir, write_text_atomic
from train.evaluation import EvaluateArgs, evaluate

ROWS: tuple[tuple[str, int | None], ...] = (
    ("paper_wall", None),
    ("open_field", None),
    ("moving_target", None),
    ("team_of_n", 3),
    ("team_of_n", 4),
)


@dataclass(frozen=True)
class Args:
    episodes: int = 20
    """Episodes per scenario row (paper_wall uses ``paper_wall_episodes``)."""
    paper_wall_episodes: int = 200
    policies: tuple[str, ...] = ("nmpfc", "apf")
    start_jitter_m: float = 0.3
    seed: int = 1000
    """Episode k of a row is reset with seed + k."""
    out: Path = Path("runs/expert")
    progress: bool = True


def _fmt(value: Any, digits: int = 2) -> str:
    return "n/a" if value is None else f"{value:.{digits}f}"


def main(args: Args) -> list[dict[str, Any]]:
    check_output_dir(args.out, "--out")
    rows = []
    for policy in args.policies:
        for scenario, n_robots in ROWS:
            episodes = args.paper_wall_episodes if scenario == "paper_wall" else args.episodes
            start = time.perf_counter()
            result = evaluate(
                EvaluateArgs(
                    policy=policy,
                    scenario=scenario,
                    n_robots=n_robots,
                    start_jitter_m=args.start_jitter_m,
                    episodes=episodes,
                    seed=args.seed,
                    progress=args.progress,
                )
            )
            result["row"] = scenario if n_robots is None else f"{scenario} (N={n_robots})"
            result["wall_clock_s"] = time.perf_counter() - start
            rows.append(result)
    write_text_atomic(args.out / "expert_table.json", json.dumps(rows, indent=2) + "\n")
    lines = [
        "| policy | scenario | episodes | success | episodes with contact | contacts o/r/t per "
        "episode | converge median (s) | distance error (m) | mean log det cov | target seen | "
        "action ms median / p95 | failed seeds |",
        "|---|---|---|---|---|---|---|---|---|---|---|---|",
    ]
    for r in rows:
        c = r["contacts"]
        failed = r["failed_seeds"]
        failed_text = ", ".join(map(str, failed[:8])) + (" ..." if len(failed) > 8 else "")
        lines.append(
            f"| {r['policy']} | {r['row']} | {r['episodes']} | {r['success_rate']:.1%} | "
            f"{r['episodes_with_contact']} | {c['robot_obstacle']:.2f} / {c['robot_robot']:.2f} / "
            f"{c['robot_target']:.2f} | {_fmt(r['time_to_converge_s']['median'])} | "
            f"{_fmt(r['distance_error_m'], 3)} | {_fmt(r['logdet_cov_mean'])} | "
            f"{r['target_seen_fraction']:.0%} | {_fmt(r['action_time_ms']['median'], 3)} / "
            f"{_fmt(r['action_time_ms']['p95'], 3)} | {failed_text or '-'} |"
        )
    table = "\n".join(lines) + "\n"
    write_text_atomic(args.out / "expert_table.md", table)
    print(table)
    return rows


if __name__ == "__main__":
    main(tyro.cli(Args))
