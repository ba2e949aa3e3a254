"""The NMPFC expert (and the APF baseline) on the project's scenarios: the README's results table.

``python benchmarks/expert_table.py --episodes 20 --out runs/expert`` evaluates every policy on
every scenario row with the same harness as ``python -m train evaluate`` and writes
``expert_table.md`` and ``expert_table.json``. Robot starts are perturbed by up to
``--start-jitter-m`` (0.3 m), so every episode differs. The metrics are those of DESIGN.md
section 6 (:mod:`train.metrics`); each failed seed is listed with the criterion it missed.
``--rows`` picks rows by label (e.g. ``--rows paper_wall "team_of_n (N=4)"``).
``--obstacle-aggregate nearest``, ``--target-clearance-m 0.4``, ``--target-clearance-gain``,
``--obstacle-weight``, ``--information-balance`` and ``--field-boundary {True,False}`` run the
NMPFC with those expert options (:class:`expert_options.ExpertOptions`: the
:class:`NMPFCConfig` fields of those names, and ``PlannerConfig.field_boundary`` of the expert's
planner).
"""

from __future__ import annotations

import json
import time
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any

import tyro
from expert_options import ExpertOptions  # the sibling module

from controllers import NMPFC
from envs import EVALUATION_START_JITTER_M, EnvConfig, RTDBConfig
from envs.env import TargetTrackingEnv
from envs.files import check_output_dir, write_text_atomic
from train.evaluation import EvaluateArgs, PolicySource, evaluate


@dataclass(frozen=True)
class Row:
    """One row of the table: a scenario, its team size and the environment it runs in."""

    scenario: str
    n_robots: int | None = None
    env: EnvConfig = field(default_factory=EnvConfig)
    note: str = ""
    """Appended to the label, for a row whose environment differs from the default."""

    @property
    def label(self) -> str:
        label = self.scenario if self.n_robots is None else f"{self.scenario} (N={self.n_robots})"
        return f"{label}, {self.note}" if self.note else label


ROWS: tuple[Row, ...] = (
    Row("paper_wall"),
    Row(
        "paper_wall",
        env=EnvConfig(rtdb=RTDBConfig(latency_steps=5, drop_probability=0.3)),
        note="RTDB drop 0.3, latency 5",
    ),
    Row("open_field"),
    Row("moving_target"),
    *(Row("ball_waypoints", n) for n in (2, 3, 4)),
    *(Row("ball_random_walk", n) for n in (2, 3, 4)),
    Row("moving_obstacles"),
    Row("cluttered"),
    *(Row("team_of_n", n) for n in (2, 3, 4, 5, 6, 8)),
)


@dataclass(frozen=True, kw_only=True)
class Args(ExpertOptions):
    episodes: int = 20
    """Episodes per scenario row (paper_wall uses ``paper_wall_episodes``)."""
    paper_wall_episodes: int = 200
    """Episodes of the plain paper_wall row."""
    policies: tuple[str, ...] = ("nmpfc", "apf")
    start_jitter_m: float = EVALUATION_START_JITTER_M
    seed: int = 1000
    """Episode k of a row is reset with seed + k."""
    rows: tuple[str, ...] = ()
    """Labels of the rows to run (empty: all)."""
    cte_reacquire_after_s: float | None = None
    """An env option, on every row: ``CTEConfig.reacquire_after_s`` (s); None keeps the
    row's (the env's default). Rows run with it say so in their label."""
    out: Path = Path("runs/expert")
    progress: bool = True
    resume: bool = False
    """Keep the rows already in ``out/expert_table.json`` that were run with the same policy,
    episodes, seed and start jitter, and run only the others (a stopped run goes on)."""


def _fmt(value: Any, digits: int = 2) -> str:
    return "n/a" if value is None else f"{value:.{digits}f}"


def _over_goal(path: dict[str, Any]) -> str:
    """`` (k over 0.5)``: the episodes whose path at rest passes the goal (rows written before
    the JSON counted them: nothing)."""
    over = path.get("episodes_over_goal")
    return "" if over is None else f" ({over} over {path['goal_m']:g})"


def _policy_source(policy: str, args: Args) -> PolicySource | None:
    """The NMPFC with the expert options of ``args``; None (the registry's) for any other
    policy or without options."""
    overrides = args.expert_overrides()
    if policy != "nmpfc" or not overrides:
        return None

    def factory(env: TargetTrackingEnv) -> dict[str, Any]:
        return {a: NMPFC.from_env(env, **overrides) for a in env.possible_agents}

    return PolicySource(f"nmpfc ({args.expert_label()})", factory=factory)


def _with_reacquisition(row: Row, reacquire_after_s: float) -> Row:
    """``row`` with its filters' re-acquisition time set, and its label saying so."""
    cte = replace(row.env.cte, reacquire_after_s=reacquire_after_s)
    note = ", ".join(filter(None, (row.note, f"CTE re-acquisition {reacquire_after_s} s")))
    return replace(row, env=replace(row.env, cte=cte), note=note)


def _failures(result: dict[str, Any], shown: int = 8) -> str:
    """Failed seeds with the criterion each missed, e.g. ``1003 (efficiency)``."""
    missed = result["missed"]
    items = [f"{seed} ({missed[str(seed)]})" for seed in result["failed_seeds"]]
    text = ", ".join(items[:shown])
    if len(items) > shown:
        text += f" ... ({len(items)} in all)"
    return text or "-"


def main(args: Args) -> list[dict[str, Any]]:
    check_output_dir(args.out, "--out")
    known = [row.label for row in ROWS]
    unknown = sorted(set(args.rows) - set(known))
    if unknown:
        raise ValueError(f"Args.rows: unknown row(s) {unknown}; rows: {known}")
    chosen = [row for row in ROWS if not args.rows or row.label in args.rows]
    path = args.out / "expert_table.json"
    kept = _finished_rows(path, args) if args.resume else {}
    results = []
    for policy in args.policies:
        source = _policy_source(policy, args)
        name = policy if source is None else source.spec
        for row in chosen:
            plain_paper_wall = row.scenario == "paper_wall" and not row.note
            episodes = args.paper_wall_episodes if plain_paper_wall else args.episodes
            if args.cte_reacquire_after_s is not None:
                row = _with_reacquisition(row, args.cte_reacquire_after_s)
            done = kept.get((name, row.label, episodes))
            if done is not None:
                print(f"== {name} {row.label}: kept from {path}", flush=True)
                results.append(done)
                continue
            print(f"== {name} {row.label}: {episodes} episodes", flush=True)
            start = time.perf_counter()
            result = evaluate(
                EvaluateArgs(
                    policy=name,
                    scenario=row.scenario,
                    n_robots=row.n_robots,
                    start_jitter_m=args.start_jitter_m,
                    episodes=episodes,
                    seed=args.seed,
                    progress=args.progress,
                    env=row.env,
                ),
                source,
            )
            result["row"] = row.label
            result["seed"], result["start_jitter_m"] = args.seed, args.start_jitter_m
            result["wall_clock_s"] = time.perf_counter() - start
            results.append(result)
            # After every row, so that a stopped run keeps what it finished (see resume).
            _write(args.out, results)
            print(
                f"   success {result['success_rate']:.0%}, contact episodes "
                f"{result['episodes_with_contact']}, {result['wall_clock_s']:.0f} s",
                flush=True,
            )
    table = _write(args.out, results)
    print(table)
    return results


def _write(out: Path, results: list[dict[str, Any]]) -> str:
    """Write the JSON and the markdown table of ``results`` (atomically); return the table."""
    write_text_atomic(out / "expert_table.json", json.dumps(results, indent=2) + "\n")
    table = markdown_table(results)
    write_text_atomic(out / "expert_table.md", table)
    return table


def _finished_rows(path: Path, args: Args) -> dict[tuple[str, str, int], dict[str, Any]]:
    """Rows of an earlier run at ``path`` made with ``args``' seed and start jitter, keyed by
    policy, row label and episodes."""
    if not path.exists():
        return {}
    try:
        earlier = json.loads(path.read_text())
    except json.JSONDecodeError as error:
        raise ValueError(f"Args.resume: {path} is not valid JSON ({error})") from error
    kept = {}
    for result in earlier:
        same = (
            result.get("seed") == args.seed and result.get("start_jitter_m") == args.start_jitter_m
        )
        if same:
            kept[(result["policy"], result["row"], result["episodes"])] = result
    return kept


def markdown_table(results: list[dict[str, Any]]) -> str:
    """The rows of :func:`main` (or of several of its JSON files) as a markdown table."""
    lines = [
        "| policy | scenario | episodes | success | episodes with contact | converge median (s) "
        "| cov. efficiency mean / min after conv. | criterion held, last 5 s | distance error (m) "
        "| path at rest, mean / max (m; episodes over the goal) | command std at rest "
        "| action ms median / p95 "
        "| failed seeds (criterion missed) |",
        "|---|---|---|---|---|---|---|---|---|---|---|---|---|",
    ]
    for r in results:
        efficiency, path = r["cov_efficiency"], r["path_at_rest_m"]
        lines.append(
            f"| {r['policy']} | {r['row']} | {r['episodes']} | {r['success_rate']:.1%} | "
            f"{r['episodes_with_contact']} | {_fmt(r['time_to_converge_s']['median'])} | "
            f"{_fmt(efficiency['mean'], 3)} / {_fmt(efficiency['min'], 3)} | "
            f"{_fmt(r['final_window_share'], 3)} | {_fmt(r['distance_error_m'], 3)} | "
            f"{_fmt(path['mean'])} / {_fmt(path['max'])}{_over_goal(path)} | "
            f"{_fmt(r['command_std_at_rest']['mean'], 3)} | "
            f"{_fmt(r['action_time_ms']['median'])} / {_fmt(r['action_time_ms']['p95'])} | "
            f"{_failures(r)} |"
        )
    return "\n".join(lines) + "\n"


if __name__ == "__main__":
    main(tyro.cli(Args))
