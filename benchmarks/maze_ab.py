"""The maze A/B of the ninth session: today's expert against the maze options, on chosen rows.

``python benchmarks/maze_ab.py --out docs/results/navigation --name maze_ab_2026-12-17`` plays
the NMPFC with the harness of ``python -m train evaluate`` on each ``--scenarios`` row, once as
it is (``base``) and once with the three options the maze diagnosis found
(``PlannerConfig(field_boundary=True)``, ``NMPFCConfig.information_balance`` ``--kappa`` and
``NMPFCConfig.obstacle_weight`` ``--obstacle-weight``), episode k reset with seed ``seed + k``
(validation seeds from 5e8). It writes ``<name>.json`` after every row: each failed seed with
the criterion it missed (DESIGN.md section 6) and "infeasible" where the drawn map leaves no
ring layout meeting the test (:func:`train.feasibility.scenario_feasibility`).
"""

from __future__ import annotations

import json
from dataclasses import dataclass, replace
from pathlib import Path
from typing import Any

import tyro
from navigation_table import play  # the sibling script's row harness

from controllers.nmpfc.config import EXPERT_PLANNER
from envs import EVALUATION_START_JITTER_M
from envs.files import check_output_dir, write_text_atomic

OPTIONS = ("boundary", "kappa", "weight", "nearest", "clearance", "gain", "gate", "way")
"""The options an arm may join with ``+``, each a change to the expert's defaults (the
planner's to ``EXPERT_PLANNER``): ``PlannerConfig.field_boundary`` True,
``information_balance`` ``--kappa``, ``obstacle_weight`` ``--obstacle-weight``,
``obstacle_aggregate="nearest"``, ``target_clearance_m`` ``--target-clearance-m`` and
``target_clearance_gain`` ``--target-clearance-gain``, ``information_gate_m``
``--information-gate-m`` and ``PlannerConfig.way_clearance_m`` ``--way-clearance-m``. On
today's defaults several are no-ops (the expert has the boundary, kappa 5, lambda_4 250, the
nearest capsule and D_T 0.4 since 2026-12-24): the committed A/B JSONs were run on the expert
of their day and say which options they set."""
NAMED_ARMS = {
    "base": (),
    "maze": ("boundary", "kappa", "weight"),
    "combined": ("boundary", "kappa", "weight", "nearest", "clearance"),
    "combined_gain": ("boundary", "kappa", "weight", "nearest", "clearance", "gain"),
}
"""The arms of the ninth session's A/Bs, by name."""


@dataclass(frozen=True)
class Args:
    scenarios: tuple[str, ...] = ("maze",)
    episodes: int = 20
    """Episodes per row and arm."""
    episodes_of: tuple[str, ...] = ()
    """Per-scenario episode counts, ``name=count`` (e.g. ``paper_wall=50``)."""
    arms: tuple[str, ...] = ("base", "maze")
    """Each arm a name of :data:`NAMED_ARMS` (``base``: the expert's defaults; ``maze``: the
    three options the maze diagnosis found; ``combined``: those and the nearest-capsule Ob with
    the target term; ``combined_gain``: that with the target's share weighted
    ``--target-clearance-gain`` times lambda_4) or options of :data:`OPTIONS` joined with
    ``+`` (e.g. ``nearest+clearance+boundary``, ``combined+gate``)."""
    kappa: float = 5.0
    """``NMPFCConfig.information_balance`` of the option ``kappa``."""
    obstacle_weight: float = 250.0
    """``NMPFCConfig.obstacle_weight`` of the option ``weight``."""
    target_clearance_m: float = 0.4
    """``NMPFCConfig.target_clearance_m`` of the option ``clearance``."""
    target_clearance_gain: float = 2.0
    """``NMPFCConfig.target_clearance_gain`` of the option ``gain``: 2 with lambda_4 250 weighs
    the target's share at the paper's 500."""
    information_gate_m: float = 0.5
    """``NMPFCConfig.information_gate_m`` of the option ``gate``."""
    way_clearance_m: float = 0.2
    """``PlannerConfig.way_clearance_m`` of the option ``way``."""
    start_jitter_m: float = EVALUATION_START_JITTER_M
    seed: int = 500_000_000
    out: Path = Path("runs/maze_ab")
    name: str = "maze_ab"
    progress: bool = False


def _options(arm: str) -> tuple[str, ...]:
    """The options of ``arm``: a named arm, or named arms and options joined with ``+``."""
    options = tuple(option for part in arm.split("+") for option in NAMED_ARMS.get(part, (part,)))
    unknown = [name for name in options if name not in OPTIONS]
    if unknown:
        raise ValueError(
            f"Args.arms: unknown arm or option(s) {unknown} in {arm!r}; arms: "
            f"{', '.join(NAMED_ARMS)}; options, joined with +: {', '.join(OPTIONS)}"
        )
    return options


def _overrides(args: Args, arm: str) -> dict[str, Any]:
    values = {
        "kappa": ("information_balance", args.kappa),
        "weight": ("obstacle_weight", args.obstacle_weight),
        "nearest": ("obstacle_aggregate", "nearest"),
        "clearance": ("target_clearance_m", args.target_clearance_m),
        "gain": ("target_clearance_gain", args.target_clearance_gain),
        "gate": ("information_gate_m", args.information_gate_m),
    }
    planner = {
        "boundary": ("field_boundary", True),
        "way": ("way_clearance_m", args.way_clearance_m),
    }
    options = _options(arm)
    overrides = dict(values[name] for name in options if name in values)
    if any(name in planner for name in options):
        # Deltas on the expert's planner, as the other options are on its NMPFCConfig.
        overrides["planner"] = replace(
            EXPERT_PLANNER, **dict(planner[name] for name in options if name in planner)
        )
    return overrides


def _run(args: Args, scenario: str, arm: str, episodes: int) -> dict[str, Any]:
    overrides = _overrides(args, arm)
    result = play(scenario, arm, overrides, episodes, args.seed, args.start_jitter_m, args.progress)
    result.update(arm=arm, options={k: repr(v) for k, v in overrides.items()})
    print(f"{scenario} {arm}: {result['success_rate']:.0%} {result['missed']}", flush=True)
    return result


def main(args: Args) -> list[dict[str, Any]]:
    check_output_dir(args.out, "--out")
    for arm in args.arms:
        _overrides(args, arm)  # an unknown arm fails here, before any episode
    args.out.mkdir(parents=True, exist_ok=True)
    counts = {k: int(v) for k, v in (item.split("=") for item in args.episodes_of)}
    rows: list[dict[str, Any]] = []
    for scenario in args.scenarios:
        for arm in args.arms:
            rows.append(_run(args, scenario, arm, counts.get(scenario, args.episodes)))
            write_text_atomic(args.out / f"{args.name}.json", json.dumps(rows, indent=1) + "\n")
    return rows


if __name__ == "__main__":
    main(tyro.cli(Args))
