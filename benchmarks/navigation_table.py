"""The NMPFC on the navigation scenarios, and the distance term's ablation: the README's
"Reaching the ring round obstacles, and searching" section.

``python benchmarks/navigation_table.py --out docs/results/navigation`` evaluates the expert with
the harness of ``python -m train evaluate`` on every navigation scenario (u_trap, l_corner, door,
far_door, narrow_door, maze, lost_ball) and on paper_wall, then the ablation scenarios (u_trap,
l_corner, door, paper_wall) with the distance term measured the other two ways
(``NMPFCConfig.distance_path``: detour, straight; the geodesic rows are the first part's). It
writes ``navigation.json`` after every row (atomically, so a stopped run keeps the rows it
finished) and ``navigation.md`` at the end; each failed seed is listed with the criterion it
missed (DESIGN.md section 6), and "infeasible" where the drawn map leaves no ring layout that
meets the test (:func:`train.feasibility.scenario_feasibility`). Robot starts are perturbed
by up to ``--start-jitter-m`` (0.3 m); episode k of a row is reset with seed ``seed + k``
(held out: the scenarios were tuned on seeds from 5e8). ``--obstacle-aggregate nearest`` runs the
expert with its obstacle term on the nearest capsule only (``NMPFCConfig.obstacle_aggregate``),
``--target-clearance-m 0.4`` with the target penalised in the obstacle term within that
clearance (``NMPFCConfig.target_clearance_m``), ``--obstacle-memory 32`` with a memory of the
static capsules each robot has seen, for its planner's map (``NMPFCConfig.obstacle_memory``);
the other options of :class:`expert_options.ExpertOptions` (``--obstacle-weight``, say) reach
the expert the same way.
"""

from __future__ import annotations

import json
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import tyro
from expert_options import ExpertOptions  # the sibling module

from controllers import NMPFC
from envs import EVALUATION_START_JITTER_M
from envs.env import TargetTrackingEnv
from envs.files import check_output_dir, write_text_atomic
from train.evaluation import EvaluateArgs, PolicySource, build_scenario, evaluate
from train.feasibility import scenario_feasibility

SCENARIOS: tuple[str, ...] = (
    "u_trap",
    "l_corner",
    "door",
    "far_door",
    "narrow_door",
    "maze",
    "lost_ball",
    "paper_wall",
)
DISTANCE_PATHS: tuple[str, ...] = ("geodesic", "detour", "straight")


@dataclass(frozen=True, kw_only=True)
class Args(ExpertOptions):
    episodes: int = 20
    """Episodes per scenario and variant (paper_wall's geodesic row uses paper_wall_episodes)."""
    paper_wall_episodes: int = 200
    scenarios: tuple[str, ...] = SCENARIOS
    """Scenarios of the geodesic rows."""
    ablation_scenarios: tuple[str, ...] = ("u_trap", "l_corner", "door", "paper_wall")
    """Scenarios of the detour and straight rows."""
    start_jitter_m: float = EVALUATION_START_JITTER_M
    seed: int = 1000
    obstacle_memory: int = 0
    """Static capsules each robot remembers for its planner's map (``NMPFCConfig.obstacle_memory``,
    0: none, the default)."""
    out: Path = Path("runs/navigation")
    progress: bool = False


def _fmt(value: Any, digits: int = 2) -> str:
    return "n/a" if value is None else f"{value:.{digits}f}"


def _run(args: Args, scenario: str, path: str, episodes: int) -> dict[str, Any]:
    aggregate, memory = args.obstacle_aggregate, args.obstacle_memory
    target_clearance = args.target_clearance_m
    others = {
        name: value
        for name, value in args.expert_options().items()
        if name not in ("obstacle_aggregate", "target_clearance_m")
    }
    label = path if aggregate is None else f"{path}, obstacles {aggregate}"
    label += "" if target_clearance is None else f", target {target_clearance} m"
    label += "".join(f", {name} {value}" for name, value in others.items())
    label += f", memory {memory}" if memory else ""
    overrides = args.expert_overrides()
    overrides.update(distance_path=path, obstacle_memory=memory)
    result = play(
        scenario, label, overrides, episodes, args.seed, args.start_jitter_m, args.progress
    )
    result.update(
        scenario=scenario,
        distance_path=path,
        obstacle_aggregate=aggregate,
        target_clearance_m=target_clearance,
        obstacle_memory=memory,
        expert_options=others,
    )
    return result


def play(
    scenario: str,
    label: str,
    overrides: dict[str, Any],
    episodes: int,
    seed: int,
    start_jitter_m: float,
    progress: bool = False,
) -> dict[str, Any]:
    """One row: the NMPFC with ``overrides`` (its :class:`NMPFCConfig` fields) on ``episodes``
    episodes of ``scenario`` from ``seed``, with the harness of ``python -m train evaluate``,
    the failed seeds' criteria, and those whose drawn map leaves no layout meeting the test
    (``infeasible_seeds``: the scenario's failure, not the expert's; train/feasibility.py)."""
    evaluate_args = EvaluateArgs(
        policy=f"nmpfc ({label})",
        scenario=scenario,
        start_jitter_m=start_jitter_m,
        episodes=episodes,
        seed=seed,
        progress=progress,
    )

    def factory(env: TargetTrackingEnv) -> dict[str, Any]:
        return {a: NMPFC.from_env(env, **overrides) for a in env.possible_agents}

    start = time.perf_counter()
    result = evaluate(evaluate_args, PolicySource(evaluate_args.policy, factory=factory))
    result.update(seed=seed, wall_clock_s=time.perf_counter() - start)
    drawn = build_scenario(scenario, start_jitter_m=start_jitter_m)
    result["infeasible_seeds"] = [
        s for s in result["failed_seeds"] if not scenario_feasibility(drawn, s).feasible
    ]
    print(f"{scenario} {label}: {result['success_rate']:.0%}", flush=True)
    return result


def markdown_table(rows: list[dict[str, Any]]) -> str:
    """The rows of :func:`main` (or of several runs joined) as the README's markdown table."""
    lines = [
        "| scenario | distance term | episodes | success | episodes with contact | "
        "converge median (s) | cov. efficiency mean | distance error (m) | target seen | "
        "min obstacle gap (m) | action ms median / p95 | failed seeds (criterion missed) |",
        "|---|---|---|---|---|---|---|---|---|---|---|---|",
    ]
    for r in rows:
        failed = [
            f"{seed} ({r['missed'][str(seed)]}"
            + (", infeasible" if seed in r["infeasible_seeds"] else "")
            + ")"
            for seed in r["failed_seeds"]
        ]
        failed_text = ", ".join(failed[:8]) + (
            f" ... ({len(failed)} in all)" if len(failed) > 8 else ""
        )
        aggregate = "" if r["obstacle_aggregate"] is None else f", Ob {r['obstacle_aggregate']}"
        if r.get("target_clearance_m") is not None:
            aggregate += f", D_T {r['target_clearance_m']}"
        aggregate += "".join(f", {k} {v}" for k, v in r.get("expert_options", {}).items())
        aggregate += f", memory {r['obstacle_memory']}" if r.get("obstacle_memory") else ""
        lines.append(
            f"| {r['scenario']} | {r['distance_path']}{aggregate} | {r['episodes']} | "
            f"{r['success_rate']:.1%} | {r['episodes_with_contact']} | "
            f"{_fmt(r['time_to_converge_s']['median'])} | "
            f"{_fmt(r['cov_efficiency']['mean'], 3)} | {_fmt(r['distance_error_m'], 3)} | "
            f"{r['target_seen_fraction']:.0%} | {_fmt(r['min_obstacle_clearance_m'])} | "
            f"{_fmt(r['action_time_ms']['median'], 3)} / {_fmt(r['action_time_ms']['p95'], 3)} | "
            f"{failed_text or '-'} |"
        )
    return "\n".join(lines) + "\n"


def main(args: Args) -> list[dict[str, Any]]:
    check_output_dir(args.out, "--out")
    runs = [
        (
            scenario,
            "geodesic",
            args.paper_wall_episodes if scenario == "paper_wall" else args.episodes,
        )
        for scenario in args.scenarios
    ]
    runs += [
        (s, path, args.episodes) for s in args.ablation_scenarios for path in DISTANCE_PATHS[1:]
    ]
    rows: list[dict[str, Any]] = []
    for scenario, path, episodes in runs:
        rows.append(_run(args, scenario, path, episodes))
        write_text_atomic(args.out / "navigation.json", json.dumps(rows, indent=2) + "\n")
    table = markdown_table(rows)
    write_text_atomic(args.out / "navigation.md", table)
    print(table)
    return rows


if __name__ == "__main__":
    main(tyro.cli(Args))
