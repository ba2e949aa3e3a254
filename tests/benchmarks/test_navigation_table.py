"""benchmarks/navigation_table.py: --obstacle-aggregate and --obstacle-memory reach the expert
and the rows."""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import pytest

from controllers.nmpfc import NMPFCConfig
from envs.env import TargetTrackingEnv
from tests.benchmarks.scripts import ROOT, load_script

RECORDED = ROOT / "docs" / "results" / "navigation" / "navigation_2026-12-16_s4.json"


def _load_module() -> Any:
    return load_script("navigation_table")


@pytest.mark.parametrize(("aggregate", "memory"), [(None, 0), ("sum", 0), (None, 32)])
def test_the_obstacle_options_reach_the_expert_and_the_table(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch, aggregate: str | None, memory: int
) -> None:
    module = _load_module()
    recorded = json.loads(RECORDED.read_text())[0]
    experts: list[Any] = []

    def fake_evaluate(args: Any, source: Any) -> dict[str, Any]:
        env = TargetTrackingEnv(scenario=args.scenario)
        experts.extend(source.factory(env).values())
        return {**recorded, "policy": args.policy, "episodes": args.episodes, "failed_seeds": []}

    monkeypatch.setattr(module, "evaluate", fake_evaluate)
    args = module.Args(
        scenarios=("door",),
        ablation_scenarios=(),
        episodes=2,
        seed=500_000_000,
        obstacle_aggregate=aggregate,
        obstacle_memory=memory,
        out=tmp_path,
    )
    (row,) = module.main(args)
    # None keeps the expert's own default (the nearest capsule), not the reward's sum.
    expected = NMPFCConfig().obstacle_aggregate if aggregate is None else aggregate
    assert expected == ("nearest" if aggregate is None else "sum")
    assert experts and all(e.objective.params.obstacle_aggregate == expected for e in experts)
    assert all(e.config.obstacle_memory == memory for e in experts)
    assert row["obstacle_aggregate"] == aggregate and row["seed"] == 500_000_000
    assert row["obstacle_memory"] == memory
    table = (tmp_path / "navigation.md").read_text()
    assert ("Ob sum" in table) == (aggregate == "sum")
    assert ("memory 32" in table) == (memory == 32)
