"""benchmarks/expert_table.py: the table is written after every row, and --resume goes on."""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import pytest

from envs import get_scenario, target_tracking_v1
from tests.benchmarks.scripts import ROOT, load_script

RECORDED = ROOT / "docs" / "results" / "expert_table_2026-12-16_s3.json"


def _load_module() -> Any:
    return load_script("expert_table")


@pytest.fixture
def table(monkeypatch: pytest.MonkeyPatch) -> Any:
    """The module, with ``evaluate`` replaced by a recorded row (one per call, in order)."""
    module = _load_module()
    recorded = json.loads(RECORDED.read_text())[0]
    calls: list[str] = []

    def fake_evaluate(args: Any, policy: Any = None) -> dict[str, Any]:
        calls.append(args.scenario)
        module.sources.append(policy)
        if args.scenario == "moving_target":
            raise KeyboardInterrupt  # the run is stopped during its second row
        return {
            **recorded,
            "policy": args.policy,
            "scenario": args.scenario,
            "episodes": args.episodes,
        }

    monkeypatch.setattr(module, "evaluate", fake_evaluate)
    module.calls = calls
    module.sources = []
    return module


def test_a_stopped_run_keeps_its_rows_and_resume_runs_only_the_rest(
    table: Any, tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    args = table.Args(rows=("open_field", "moving_target"), policies=("apf",), out=tmp_path)
    with pytest.raises(KeyboardInterrupt):
        table.main(args)
    written = json.loads((tmp_path / "expert_table.json").read_text())
    assert [row["row"] for row in written] == ["open_field"]
    assert "open_field" in (tmp_path / "expert_table.md").read_text()

    table.calls.clear()
    monkeypatch.setattr(
        table, "evaluate", lambda a, policy=None: {**written[0], "scenario": a.scenario}
    )
    results = table.main(table.Args(**{**args.__dict__, "resume": True}))
    assert [row["row"] for row in results] == ["open_field", "moving_target"]
    assert results[0] == written[0]


def test_resume_reruns_rows_made_with_another_seed(table: Any, tmp_path: Path) -> None:
    args = table.Args(rows=("open_field",), policies=("apf",), out=tmp_path)
    table.main(args)
    table.calls.clear()
    table.main(table.Args(**{**args.__dict__, "resume": True}))
    assert table.calls == []
    table.main(table.Args(**{**args.__dict__, "resume": True, "seed": 7}))
    assert table.calls == ["open_field"]


def test_resume_refuses_a_broken_file(table: Any, tmp_path: Path) -> None:
    (tmp_path / "expert_table.json").write_text("[{")
    args = table.Args(rows=("open_field",), policies=("apf",), out=tmp_path, resume=True)
    with pytest.raises(ValueError, match="Args.resume"):
        table.main(args)


def test_expert_options_reach_the_nmpfc_rows_only(table: Any, tmp_path: Path) -> None:
    args = table.Args(
        rows=("open_field",),
        policies=("nmpfc", "apf"),
        out=tmp_path,
        obstacle_aggregate="nearest",
        target_clearance_m=0.4,
    )
    results = table.main(args)
    nmpfc, apf = table.sources
    assert apf is None and results[1]["policy"] == "apf"
    env = target_tracking_v1.parallel_env(scenario=get_scenario("open_field"))
    config = next(iter(nmpfc.factory(env).values())).config
    assert (config.obstacle_aggregate, config.target_clearance_m) == ("nearest", 0.4)
    assert results[0]["policy"] == "nmpfc (obstacle_aggregate nearest, target_clearance_m 0.4)"
    plain = table.Args(rows=("open_field",), policies=("nmpfc",), out=tmp_path)
    table.sources.clear()
    table.main(plain)
    assert table.sources == [None]


def test_the_maze_and_target_gain_options_reach_the_nmpfc(table: Any) -> None:
    args = table.Args(
        target_clearance_m=0.4,
        target_clearance_gain=2.0,
        obstacle_weight=250.0,
        information_balance=5.0,
        field_boundary=True,
    )
    source = table._policy_source("nmpfc", args)
    assert source.spec == (
        "nmpfc (target_clearance_m 0.4, target_clearance_gain 2.0, obstacle_weight 250.0, "
        "information_balance 5.0, field_boundary True)"
    )
    env = target_tracking_v1.parallel_env(scenario=get_scenario("open_field"))
    config = next(iter(source.factory(env).values())).config
    assert config.planner.field_boundary and config.information_balance == 5.0
    cost = config.expert_cost
    assert (cost.weight_obstacles, cost.target_clearance_gain) == (250.0, 2.0)
    assert table._policy_source("apf", args) is None
    assert table._policy_source("nmpfc", table.Args()) is None


def test_the_cte_reacquisition_reaches_every_row_and_its_label(table: Any) -> None:
    row = table._with_reacquisition(table.ROWS[1], 0.3)
    assert row.env.cte.reacquire_after_s == 0.3
    assert row.env.rtdb == table.ROWS[1].env.rtdb
    assert row.label == "paper_wall, RTDB drop 0.3, latency 5, CTE re-acquisition 0.3 s"
    assert table._with_reacquisition(table.ROWS[0], 0.3).label == (
        "paper_wall, CTE re-acquisition 0.3 s"
    )


def test_the_plain_paper_wall_row_keeps_its_episodes_under_the_reacquisition(
    table: Any, tmp_path: Path
) -> None:
    args = table.Args(
        rows=("paper_wall",),
        policies=("apf",),
        out=tmp_path,
        paper_wall_episodes=7,
        cte_reacquire_after_s=0.3,
    )
    (result,) = table.main(args)
    assert result["episodes"] == 7
    assert result["row"] == "paper_wall, CTE re-acquisition 0.3 s"


def test_field_boundary_off_changes_only_that_field_of_the_experts_planner(table: Any) -> None:
    from controllers.nmpfc.config import EXPERT_PLANNER

    assert EXPERT_PLANNER.field_boundary  # so that True alone would change nothing
    source = table._policy_source("nmpfc", table.Args(field_boundary=False))
    assert source.spec == "nmpfc (field_boundary False)"
    env = target_tracking_v1.parallel_env(scenario=get_scenario("open_field"))
    planner = next(iter(source.factory(env).values())).config.planner
    assert not planner.field_boundary
    assert planner.way_clearance_m == EXPERT_PLANNER.way_clearance_m == 0.2
