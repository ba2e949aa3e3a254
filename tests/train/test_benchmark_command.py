"""The benchmark command end to end with tiny budgets, and its argument errors."""

from __future__ import annotations

import json
import shutil
import sys

import pytest

import train.benchmark
from baselines import BCConfig
from envs.info_keys import CONTACT_KINDS
from train.__main__ import main
from train.bc import BCArgs, bc
from train.benchmark import BenchmarkArgs, PolicySpec, benchmark, markdown_table, parse_policies
from train.collect import CollectArgs, collect

POLICIES = ("nmpfc", "apf", "zero", "bc")
SCENARIOS = ("paper_wall", "open_field")


@pytest.fixture(scope="module")
def bc_checkpoint(tmp_path_factory):
    workdir = tmp_path_factory.mktemp("benchmark")
    demos = workdir / "demos.npz"
    collect(CollectArgs(episodes=2, time_limit_s=0.8, out=demos, progress=False))
    out = workdir / "bc.pt"
    bc(BCArgs(demos=demos, out=out, bc=BCConfig(epochs=1), progress=False))
    return out


def test_benchmark_writes_every_row_the_table_and_the_plot(
    monkeypatch, capsys, tmp_path, bc_checkpoint
):
    out = tmp_path / "bench"
    monkeypatch.setattr(sys, "argv", [
        "train", "benchmark", "--scenarios", ",".join(SCENARIOS),
        "--policies", f"nmpfc,apf,zero,bc={bc_checkpoint}", "--episodes", "1",
        "--time-limit-s", "0.8", "--out", str(out), "--no-progress",
    ])  # fmt: skip
    main()
    printed = capsys.readouterr().out
    report = json.loads((out / "benchmark.json").read_text())
    pairs = [(row["policy"], row["scenario"]) for row in report["rows"]]
    assert sorted(pairs) == sorted((p, s) for p in POLICIES for s in SCENARIOS)
    assert all(row["episodes"] == 1 for row in report["rows"])
    assert report["seeds"] == [train.benchmark.HELD_OUT_SEED]
    by_label = {entry["policy"]: entry for entry in report["policies"]}
    assert by_label["nmpfc"]["training"] is None
    assert by_label["bc"]["training"]["kind"] == "behaviour_cloning"
    assert by_label["bc"]["training_seeds_known"]
    table = (out / "benchmark.md").read_text()
    assert table.count("\n| ") == 1 + len(POLICIES) * len(SCENARIOS)  # header and rows
    assert table in printed
    assert (out / "benchmark.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


def test_unknown_policy_or_scenario_names_are_refused():
    with pytest.raises(ValueError, match="unknown policy 'nmpfcc'"):
        BenchmarkArgs(policies=("nmpfc,nmpfcc",))
    with pytest.raises(ValueError, match="unknown"):
        BenchmarkArgs(scenarios=("paper_wal",))
    with pytest.raises(ValueError, match="more than once"):
        BenchmarkArgs(policies=("nmpfc", "nmpfc=runs/a.pt"))


def test_policies_are_labelled_by_name(tmp_path):
    assert parse_policies(["nmpfc,bc=runs/bc.pt", "runs/ppo.zip"]) == [
        PolicySpec("nmpfc", "nmpfc"),
        PolicySpec("bc", "runs/bc.pt"),
        PolicySpec("runs/ppo.zip", "runs/ppo.zip"),
    ]


def test_missing_policy_files_are_refused_before_any_evaluation(monkeypatch, tmp_path):
    def no_evaluation(*_: object, **__: object) -> None:
        raise AssertionError("evaluated before checking the policy files")

    monkeypatch.setattr(train.benchmark, "evaluate", no_evaluation)
    args = BenchmarkArgs(
        policies=(f"nmpfc,bc={tmp_path / 'missing.pt'},ppo={tmp_path / 'gone.zip'}",),
        out=tmp_path / "bench",
    )
    with pytest.raises(FileNotFoundError, match="bc: .*missing.pt; ppo: .*gone.zip"):
        benchmark(args)
    assert not (tmp_path / "bench").exists()


def test_evaluation_seeds_among_the_training_seeds_are_refused(tmp_path, bc_checkpoint):
    args = BenchmarkArgs(policies=(f"bc={bc_checkpoint}",), seed=1, out=tmp_path / "bench")
    with pytest.raises(ValueError, match="BenchmarkArgs.seed: .*training seed"):
        benchmark(args)


def test_a_scenario_field_in_the_path_gives_each_scenario_its_own_file(tmp_path, bc_checkpoint):
    for scenario in SCENARIOS:
        shutil.copy(bc_checkpoint, tmp_path / f"bc_{scenario}.pt")
    pattern = f"bc={tmp_path / 'bc_{scenario}.pt'}"
    args = BenchmarkArgs(
        scenarios=SCENARIOS,
        policies=(pattern,),
        episodes=1,
        time_limit_s=0.8,
        out=tmp_path / "bench",
        progress=False,
    )
    report = benchmark(args)
    assert {row["scenario"]: row["source"] for row in report["rows"]} == {
        scenario: str(tmp_path / f"bc_{scenario}.pt") for scenario in SCENARIOS
    }
    (tmp_path / "bc_open_field.pt").unlink()
    with pytest.raises(FileNotFoundError, match="bc: .*bc_open_field.pt$"):
        benchmark(args)


def test_the_table_reports_efficiency_rest_and_each_failed_seeds_criterion():
    row = {
        "policy": "nmpfc",
        "scenario": "paper_wall",
        "success_rate": 0.5,
        "episodes": 2,
        "episodes_with_contact": 1,
        "contacts": dict.fromkeys(CONTACT_KINDS, 0.5),
        "time_to_converge_s": {"mean": 1.25, "median": 1.25},
        "distance_error_m": 0.0123,
        "cov_efficiency": {"mean": 0.9876, "min": 0.95},
        "path_at_rest_m": {"mean": 0.4321, "max": 0.5},
        "command_std_at_rest": {"mean": 0.0087, "max": 0.01},
        "action_time_ms": {"median": 4.5, "p95": 6.25},
        "failed_seeds": [7],
        "missed": {"7": "contact"},
    }
    table = markdown_table([row], BenchmarkArgs(episodes=2))
    line = table.splitlines()[-1]
    assert line.count("|") == table.splitlines()[2].count("|")  # as many cells as the header
    for cell in (
        "50%",
        "1/2",
        "1.25",
        "0.012",
        "0.988",
        "0.43",
        "0.009",
        "4.5",
        "6.25",
        "7 (contact)",
    ):
        assert f"| {cell} |" in line, cell
