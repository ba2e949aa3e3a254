"""Benchmark every policy on every scenario on held-out seeds: the issue-4 comparison table.

``python -m train benchmark --scenarios paper_wall,open_field,moving_target --episodes N
--policies nmpfc,apf,bc=runs/bc.pt,dagger=runs/dagger.pt,ppo=runs/ppo.pt --out runs/benchmark``
runs :func:`train.evaluation.evaluate` for each (policy, scenario) pair and writes
``benchmark.json`` (every row, and each trained policy's recorded training metadata),
``benchmark.md`` (the table, also printed) and ``benchmark.png`` (one bar panel per metric).

Policies are built-in names (``nmpfc``, ``apf``, ``zero``, ``random``), labelled by that name, or
``label=path`` of a trained policy file (``.pt`` from ``bc``, ``dagger``, ``ppo`` or
``mappo``; an SB3 ``.zip`` or an RLlib checkpoint directory only with ``--trust-pickle``),
labelled ``label``. A path holding ``{scenario}`` names one file per scenario (e.g.
``dagger=runs/dagger_{scenario}.pt``: a student trained on each scenario is evaluated on its
own). Every file is found and loaded before the first episode is played.

Held-out seeds: episode k of every scenario is reset with seed ``seed + k``; the default
``seed`` is :data:`HELD_OUT_SEED`. The training commands use these reset seeds, all far below
it with their defaults: ``collect`` ``seed + k``; ``dagger`` ``seed + k`` in iteration 0 and
``seed + i * 100_000 + k`` in iteration ``i`` (``baselines.dagger.SEED_STRIDE``), so 100 000 and
its multiples are *training* seeds; ``ppo`` seeds only the first reset of its environments
(from ``seed``) and lets the episodes after it draw from their generators. When a
checkpoint records its training seeds (a ``training_seeds`` metadata entry, or the ``demos``
file that ``train bc`` records, if it is still there) overlapping evaluation seeds are refused.
"""

from __future__ import annotations

import json
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
from matplotlib.figure import Figure

from baselines import LearnedPolicy, load_demonstrations, load_policy
from baselines.registry import (
    POLICY_FILES,
    check_policy,
    is_policy_name,
    policy_file_kind,
    policy_names,
)
from controllers import Controller
from envs import EVALUATION_START_JITTER_M, ObservationLayout, list_scenarios
from envs.files import check_output_dir, replace_atomically, write_text_atomic
from envs.info_keys import CONTACT_KINDS
from envs.validation import require_integers
from train.backends import BackendOptions
from train.evaluation import EpisodeOptions, EvaluateArgs, PolicySource, SharedPolicy, evaluate

HELD_OUT_SEED = 1_000_000_000
"""Default first evaluation seed (``train dagger`` validates on seeds from 5e8, below it)."""

POLICY_FILE_SUFFIXES = tuple(kind for kind in POLICY_FILES if kind.startswith("."))
"""The file kinds a bare path may name (an RLlib directory needs ``label=path``)."""


@dataclass(frozen=True, kw_only=True)
class BenchmarkArgs(EpisodeOptions):
    """Evaluate several policies on several scenarios on held-out seeds."""

    scenarios: tuple[str, ...] = ("paper_wall", "open_field", "moving_target")
    """Registered scenario names, comma- or space-separated."""
    policies: tuple[str, ...] = ("nmpfc", "apf")
    """Built-in names or ``label=path`` of trained policy files, comma- or space-separated."""
    episodes: int = 20
    """Episodes per policy and scenario; episode k is reset with seed ``seed + k``."""
    seed: int = HELD_OUT_SEED
    """First evaluation seed: keep it apart from every training seed (module docstring)."""
    start_jitter_m: float | None = EVALUATION_START_JITTER_M
    """Perturb robot starts by up to this distance at each reset (m); None keeps the scenario's."""
    time_limit_s: float | None = None
    """Episode length (s); None keeps each scenario's."""
    out: Path = Path("runs/benchmark")
    """Writes benchmark.json, benchmark.md and benchmark.png here."""

    def __post_init__(self) -> None:
        require_integers(self, ("episodes",), 1)
        require_integers(self, ("seed",), 0)
        scenarios = self.scenario_names
        if not scenarios:
            raise ValueError("BenchmarkArgs.scenarios names no scenario")
        unknown = sorted(set(scenarios) - set(list_scenarios()))
        if unknown:
            raise ValueError(
                f"BenchmarkArgs.scenarios: unknown {unknown}; registered: {list_scenarios()}"
            )
        if len(set(scenarios)) != len(scenarios):
            raise ValueError(f"BenchmarkArgs.scenarios repeats a name: {scenarios}")
        parse_policies(self.policies)

    @property
    def scenario_names(self) -> list[str]:
        return _split(self.scenarios)

    @property
    def seeds(self) -> range:
        return range(self.seed, self.seed + self.episodes)


SCENARIO_FIELD = "{scenario}"
"""In a policy file path, replaced by each scenario's name."""


@dataclass(frozen=True)
class PolicySpec:
    """A policy to benchmark: its label and a built-in name or a policy file path."""

    label: str
    source: str

    @property
    def builtin(self) -> bool:
        return is_policy_name(self.source)

    def path(self, scenario: str) -> str:
        """The policy file for ``scenario`` (``{scenario}`` in the path replaced)."""
        return self.source.replace(SCENARIO_FIELD, scenario)


def _split(entries: Sequence[str]) -> list[str]:
    return [part.strip() for entry in entries for part in entry.split(",") if part.strip()]


def parse_policies(entries: Sequence[str]) -> list[PolicySpec]:
    """``nmpfc``, ``bc=runs/bc.pt`` or a bare ``.pt``/``.zip`` path, each as a :class:`PolicySpec`.

    Raises:
        ValueError: no policy, an unknown built-in name, an empty label or path, or a label
            given twice.
    """
    specs = []
    for entry in _split(entries):
        label, has_path, source = entry.partition("=")
        if not has_path:
            source = label
            if not is_policy_name(source) and Path(source).suffix not in POLICY_FILE_SUFFIXES:
                raise ValueError(
                    f"BenchmarkArgs.policies: unknown policy {source!r}; use one of "
                    f"{policy_names()} or label=path of a trained policy file "
                    f"({', '.join(POLICY_FILE_SUFFIXES)})"
                )
        elif not label.strip() or not source.strip():
            raise ValueError(f"BenchmarkArgs.policies: {entry!r} needs both a label and a path")
        specs.append(PolicySpec(label.strip(), source.strip()))
    if not specs:
        raise ValueError("BenchmarkArgs.policies names no policy")
    labels = [spec.label for spec in specs]
    repeated = sorted({label for label in labels if labels.count(label) > 1})
    if repeated:
        raise ValueError(f"BenchmarkArgs.policies: labels {repeated} are given more than once")
    return specs


@dataclass
class _LayoutOnly:
    """What :func:`baselines.load_policy` reads from an environment."""

    layout: ObservationLayout


@dataclass(frozen=True)
class _LoadedPolicy:
    spec: PolicySpec
    scenario: str
    controller: Controller | None
    """The trained policy, shared by every robot (None for built-ins and RLlib checkpoints,
    whose controllers are built per environment)."""
    training: dict[str, Any] | None
    training_seeds_known: bool
    trust_pickle: bool = False

    @property
    def source(self) -> str:
        return self.spec.source if self.spec.builtin else self.spec.path(self.scenario)

    def policy_source(self, backend: BackendOptions) -> PolicySource:
        """How the episodes get the policy: the loaded one here, its file's content on Ray."""
        if self.controller is None or not backend.is_local:
            return PolicySource.of(self.source, backend, trust_pickle=self.trust_pickle)
        return PolicySource(self.source, factory=SharedPolicy(self.controller))


def recorded_training_seeds(metadata: dict[str, Any]) -> set[int] | None:
    """The reset seeds a checkpoint says it was trained on, or None when it does not say.

    Read from a ``training_seeds`` entry and from the ``demos`` file ``train bc`` records (when
    that file still exists).
    """
    seeds: set[int] = set()
    known = False
    if "training_seeds" in metadata:
        seeds.update(int(seed) for seed in metadata["training_seeds"])
        known = True
    demos = metadata.get("demos")
    if isinstance(demos, str) and Path(demos).is_file():
        seeds.update(int(seed) for seed in np.unique(load_demonstrations(Path(demos)).seed))
        known = True
    return seeds if known else None


def _load_trained(
    path: str, holder: _LayoutOnly, trust_pickle: bool
) -> tuple[Controller | None, dict[str, Any], set[int] | None]:
    """A trained policy, its metadata and its recorded training seeds. An RLlib checkpoint
    directory is only checked here (controller None): its controllers are built per env."""
    check_policy(path, trust_pickle)
    if policy_file_kind(path) == "rllib":
        from baselines.rllib import check_rllib_checkpoint

        metadata = check_rllib_checkpoint(path, holder.layout)
        return None, metadata, recorded_training_seeds(metadata)
    policy = load_policy(path, holder, trust_pickle=trust_pickle)
    metadata = policy.metadata if isinstance(policy, LearnedPolicy) else {}
    return policy, metadata, recorded_training_seeds(metadata)


def load_policies(args: BenchmarkArgs) -> list[_LoadedPolicy]:
    """Find and load every policy file, and check that no evaluation seed was a training seed.

    Raises:
        FileNotFoundError: a policy file or RLlib checkpoint directory does not exist (all
            missing ones are named).
        ValueError: a file does not load for ``args.env``'s observation layout, or the
            evaluation seeds overlap a policy's recorded training seeds.
    """
    specs = parse_policies(args.policies)
    scenarios = args.scenario_names
    missing = sorted(
        {
            f"{spec.label}: {spec.path(scenario)}"
            for spec in specs
            for scenario in scenarios
            if not spec.builtin and not Path(spec.path(scenario)).exists()
        }
    )
    if missing:
        raise FileNotFoundError(f"BenchmarkArgs.policies: no policy file at {'; '.join(missing)}")
    holder = _LayoutOnly(ObservationLayout(args.env.max_team_size, args.env.max_obstacles_observed))
    loaded = []
    files: dict[str, tuple[Controller | None, dict[str, Any], set[int] | None]] = {}
    for spec in specs:
        for scenario in scenarios:
            if spec.builtin:
                loaded.append(_LoadedPolicy(spec, scenario, None, None, False))
                continue
            path = spec.path(scenario)
            if path not in files:
                files[path] = _load_trained(path, holder, args.trust_pickle)
            controller, metadata, training_seeds = files[path]
            shared = sorted(set(args.seeds) & (training_seeds or set()))
            if shared:
                raise ValueError(
                    f"BenchmarkArgs.seed: evaluation seeds {args.seed}.."
                    f"{args.seed + args.episodes - 1} include {len(shared)} training seed(s) of "
                    f"policy {spec.label!r} ({path}, first {shared[0]}); choose a --seed whose "
                    "episodes avoid them"
                )
            loaded.append(
                _LoadedPolicy(
                    spec,
                    scenario,
                    controller,
                    metadata,
                    training_seeds is not None,
                    args.trust_pickle,
                )
            )
    return loaded


def benchmark(args: BenchmarkArgs) -> dict[str, Any]:
    """Evaluate every policy on every scenario, write the JSON, table and plot; return the JSON."""
    check_output_dir(args.out, "--out")
    policies = load_policies(args)
    rows = []
    for policy in policies:
        evaluate_args = EvaluateArgs(
            policy=policy.spec.label,
            scenario=policy.scenario,
            start_jitter_m=args.start_jitter_m,
            time_limit_s=args.time_limit_s,
            episodes=args.episodes,
            seed=args.seed,
            progress=args.progress,
            env=args.env,
            criteria=args.criteria,
            backend=args.backend,
        )
        result = evaluate(evaluate_args, policy.policy_source(args.backend))
        rows.append({**result, "source": policy.source})
    report = {
        "episodes": args.episodes,
        "seeds": list(args.seeds),
        "start_jitter_m": args.start_jitter_m,
        "time_limit_s": args.time_limit_s,
        "policies": [
            {
                "policy": p.spec.label,
                "scenario": p.scenario,
                "source": p.source,
                "training": p.training,
                "training_seeds_known": p.training_seeds_known,
            }
            for p in policies
        ],
        "rows": rows,
    }
    write_text_atomic(args.out / "benchmark.json", json.dumps(report, indent=2) + "\n")
    table = markdown_table(rows, args)
    write_text_atomic(args.out / "benchmark.md", table)
    plot(rows, args.out / "benchmark.png")
    print(table)
    return report


def _fmt(value: float | None, spec: str) -> str:
    return "n/a" if value is None else format(value, spec)


def _seed_list(seeds: list[str], shown: int = 5) -> str:
    """The first ``shown`` failed seeds; the JSON has them all."""
    if not seeds:
        return "none"
    listed = ", ".join(str(seed) for seed in seeds[:shown])
    return listed if len(seeds) <= shown else f"{listed}, ... ({len(seeds)} in all)"


def _missed_seeds(row: dict[str, Any]) -> list[str]:
    """Each failed seed with the criterion it missed (``train.metrics.EpisodeSummary.missed``)."""
    missed = row.get("missed", {})
    return [
        f"{seed} ({missed[str(seed)]})" if str(seed) in missed else str(seed)
        for seed in row["failed_seeds"]
    ]


def markdown_table(rows: list[dict[str, Any]], args: BenchmarkArgs) -> str:
    """The benchmark as a markdown table, one line per (policy, scenario)."""
    time_limit = "each scenario's" if args.time_limit_s is None else f"{args.time_limit_s} s"
    jitter = "the scenario's" if args.start_jitter_m is None else f"up to {args.start_jitter_m} m"
    lines = [
        f"Benchmark: {args.episodes} episodes per policy and scenario on held-out seeds "
        f"{args.seed}..{args.seed + args.episodes - 1}, start perturbation {jitter}, "
        f"time limit {time_limit}.",
        "",
        "| policy | scenario | success | episodes with contact | robot-obstacle contacts / ep "
        "| robot-robot contacts / ep | robot-target contacts / ep | converge median (s) "
        "| distance error (m) | cov. efficiency mean | criterion held, last 5 s "
        "| path at rest mean (m) | command std at rest | action time median (ms) "
        "| action time p95 (ms) | failed seeds (criterion) |",
        "|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|",
    ]
    for row in rows:
        contacts = " | ".join(f"{row['contacts'][kind]:.2f}" for kind in CONTACT_KINDS)
        lines.append(
            f"| {row['policy']} | {row['scenario']} | {row['success_rate']:.0%} | "
            f"{row['episodes_with_contact']}/{row['episodes']} | {contacts} | "
            f"{_fmt(row['time_to_converge_s']['median'], '.2f')} | "
            f"{_fmt(row['distance_error_m'], '.3f')} | "
            f"{_fmt(row['cov_efficiency']['mean'], '.3f')} | "
            f"{_fmt(row.get('final_window_share'), '.0%')} | "
            f"{_fmt(row['path_at_rest_m']['mean'], '.2f')} | "
            f"{_fmt(row['command_std_at_rest']['mean'], '.3f')} | "
            f"{_fmt(row['action_time_ms']['median'], '.3g')} | "
            f"{_fmt(row['action_time_ms']['p95'], '.3g')} | "
            f"{_seed_list(_missed_seeds(row))} |"
        )
    return "\n".join(lines) + "\n"


def _value(value: float | None) -> float:
    return np.nan if value is None else float(value)


@dataclass(frozen=True)
class _Panel:
    title: str
    value: Callable[[dict[str, Any]], float]
    log_scale: bool = False
    lowest: float | None = None
    """Bottom of the y axis (None: matplotlib's choice)."""
    highest: float | None = None
    """Top of the y axis (None: matplotlib's choice)."""


PANELS = (
    _Panel("success rate", lambda row: row["success_rate"], lowest=0.0, highest=1.0),
    _Panel(
        "contacts per episode",
        lambda row: sum(row["contacts"][kind] for kind in CONTACT_KINDS),
        lowest=0.0,
    ),
    _Panel("distance error (m)", lambda row: _value(row["distance_error_m"]), lowest=0.0),
    _Panel(
        "covariance efficiency, mean",
        lambda row: _value(row["cov_efficiency"]["mean"]),
        lowest=0.0,
        highest=1.0,
    ),
    _Panel("path at rest, mean (m)", lambda row: _value(row["path_at_rest_m"]["mean"]), lowest=0.0),
    _Panel(
        "action time, median (ms)",
        lambda row: _value(row["action_time_ms"]["median"]),
        log_scale=True,
    ),
)
"""One bar panel per metric of the plot."""


def plot(rows: list[dict[str, Any]], path: Path) -> None:
    """Bar panels, one per metric: bars grouped by scenario, one colour per policy."""
    policies = list(dict.fromkeys(row["policy"] for row in rows))
    scenarios = list(dict.fromkeys(row["scenario"] for row in rows))
    by_pair = {(row["policy"], row["scenario"]): row for row in rows}
    width = 0.8 / len(policies)
    positions = np.arange(len(scenarios))
    figure = Figure(figsize=(4.0 * len(PANELS), 4.0), layout="constrained")
    axes = figure.subplots(1, len(PANELS))
    for axis, panel in zip(axes, PANELS, strict=True):
        for k, policy in enumerate(policies):
            heights = [
                panel.value(by_pair[policy, s]) if (policy, s) in by_pair else np.nan
                for s in scenarios
            ]
            offset = (k - (len(policies) - 1) / 2) * width
            axis.bar(positions + offset, heights, width, label=policy, color=f"C{k % 10}")
        axis.set_title(panel.title)
        axis.set_xticks(positions, scenarios, rotation=20)
        axis.set_xlim(-0.5, len(scenarios) - 0.5)
        if panel.log_scale:
            axis.set_yscale("log")
        axis.set_ylim(bottom=panel.lowest, top=panel.highest)
    axes[0].legend()
    replace_atomically(path, lambda temporary: figure.savefig(temporary, dpi=100))
