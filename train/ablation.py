"""Ablation of the NMPFC's avoidance terms: the three forms, protection zones on and off.

``python -m train ablation --scenario paper_wall --episodes N`` evaluates the NMPFC with the mate
and obstacle terms in the linear form (eq. 5, 6: the paper's proposal), the inverse-square form
(eq. 4) and the classic repulsive potential (eq. 2), each with protection zones on and off, plus
the distance term measured three ways (``NMPFCConfig.distance_path``: the planner's geodesic,
the one-obstacle detour, the paper's straight distance), and writes a markdown table. The paper
claims the linear form keeps robots apart better than eq. (4); the table says what we find. On
paper_wall no robot comes inside a protection zone, so zones on and off play the same episodes;
``--scenario team_of_n --n-robots 8 --forms linear --no-paper-cost`` is a case where the zones
trigger (eight robots on a 1 m ring sit closer than D_M).
"""

from __future__ import annotations

import dataclasses
import json
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from controllers import NMPFC
from envs import EVALUATION_START_JITTER_M, EnvConfig
from envs.cost import AVOIDANCE_FORMS, AvoidanceForm
from envs.env import TargetTrackingEnv
from envs.files import check_output_dir, write_text_atomic
from train.evaluation import EvaluateArgs, PolicySource, evaluate
from train.metrics import ConvergenceCriteria


@dataclass(frozen=True, kw_only=True)
class AblationArgs:
    """Evaluate the avoidance forms and protection zones of the NMPFC."""

    scenario: str = "paper_wall"
    n_robots: int | None = None
    """Team size, for scenarios that take one (team_of_n)."""
    forms: tuple[AvoidanceForm, ...] = AVOIDANCE_FORMS
    """Avoidance forms to play, each with zones on and off."""
    paper_cost: bool = True
    """Also play the paper's cost without the detour."""
    episodes: int = 20
    seed: int = 1000
    start_jitter_m: float = EVALUATION_START_JITTER_M
    """Perturb robot starts by up to this distance (m)."""
    time_limit_s: float | None = None
    """Episode length (s); None keeps the scenario's."""
    out: Path = Path("runs/ablation")
    """Writes ablation.md and ablation.json here."""
    progress: bool = True
    env: EnvConfig = field(default_factory=EnvConfig)
    criteria: ConvergenceCriteria = field(default_factory=ConvergenceCriteria)


@dataclass(frozen=True)
class Variant:
    name: str
    avoidance_form: AvoidanceForm
    protection_zones: bool
    distance_path: str = "geodesic"


def variants(
    forms: tuple[AvoidanceForm, ...] = AVOIDANCE_FORMS, paper_cost: bool = True
) -> list[Variant]:
    """Each form with protection zones on and off (geodesic distance), then (``paper_cost``)
    the linear form with the detour and with the paper's straight distance."""
    out = [
        Variant(f"{form}, zones {'on' if zones else 'off'}", form, zones)
        for form in forms
        for zones in (True, False)
    ]
    if paper_cost:
        out.append(Variant("linear, zones on, detour (one obstacle)", "linear", True, "detour"))
        out.append(
            Variant(
                "linear, zones on, straight distance (paper's cost only)",
                "linear",
                True,
                "straight",
            )
        )
    return out


def ablation(args: AblationArgs) -> list[dict[str, Any]]:
    """Run every variant, write the table and the JSON, return the rows."""
    check_output_dir(args.out, "--out")
    rows = []
    for variant in variants(args.forms, args.paper_cost):
        cost = dataclasses.replace(
            args.env.reward.cost,
            avoidance_form=variant.avoidance_form,
            protection_zones=variant.protection_zones,
        )
        env_config = dataclasses.replace(
            args.env, reward=dataclasses.replace(args.env.reward, cost=cost)
        )
        evaluate_args = EvaluateArgs(
            policy=f"nmpfc ({variant.name})",
            scenario=args.scenario,
            n_robots=args.n_robots,
            start_jitter_m=args.start_jitter_m,
            time_limit_s=args.time_limit_s,
            episodes=args.episodes,
            seed=args.seed,
            progress=args.progress,
            env=env_config,
            criteria=args.criteria,
        )

        def factory(env: TargetTrackingEnv, path: str = variant.distance_path) -> dict[str, Any]:
            return {a: NMPFC.from_env(env, distance_path=path) for a in env.possible_agents}

        result = evaluate(evaluate_args, PolicySource(evaluate_args.policy, factory=factory))
        rows.append({"variant": variant.name, **result})
    write_text_atomic(args.out / "ablation.json", json.dumps(rows, indent=2) + "\n")
    table = markdown_table(rows, args)
    write_text_atomic(args.out / "ablation.md", table)
    print(table)
    return rows


def _failures(row: dict[str, Any], shown: int = 6) -> str:
    items = [f"{seed} ({row['missed'][str(seed)]})" for seed in row["failed_seeds"]]
    more = f" ... ({len(items)} in all)" if len(items) > shown else ""
    return ", ".join(items[:shown]) + more or "-"


def _fmt(value: Any, digits: int = 2) -> str:
    return "n/a" if value is None else f"{value:.{digits}f}"


def markdown_table(rows: list[dict[str, Any]], args: AblationArgs) -> str:
    """The ablation as a markdown table."""
    team = "" if args.n_robots is None else f" (N={args.n_robots})"
    lines = [
        f"Ablation on `{args.scenario}`{team}, {args.episodes} episodes per variant, seeds "
        f"{args.seed}..{args.seed + args.episodes - 1}, starts perturbed by up to "
        f"{args.start_jitter_m} m.",
        "",
        "| variant | success | episodes with contact | min robot-robot gap (m) | "
        "min obstacle gap (m) | time to converge, median (s) | distance error (m) | "
        "cov. efficiency mean | failed seeds (criterion missed) |",
        "|---|---|---|---|---|---|---|---|---|",
    ]
    for row in rows:
        lines.append(
            f"| {row['variant']} | {row['success_rate']:.0%} | {row['episodes_with_contact']} | "
            f"{_fmt(row['min_mate_clearance_m'])} | {_fmt(row['min_obstacle_clearance_m'])} | "
            f"{_fmt(row['time_to_converge_s']['median'])} | {_fmt(row['distance_error_m'], 3)} | "
            f"{_fmt(row['cov_efficiency']['mean'], 3)} | {_failures(row)} |"
        )
    return "\n".join(lines) + "\n"
