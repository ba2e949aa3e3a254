"""benchmarks/maze_ab.py: the arms, by name or as options joined with +."""

from __future__ import annotations

from typing import Any

import pytest

from tests.benchmarks.scripts import load_script


@pytest.fixture
def ab() -> Any:
    return load_script("maze_ab")  # with its sibling navigation_table


def test_named_arms_and_joined_options_give_the_same_overrides(ab: Any) -> None:
    args = ab.Args()
    assert ab._overrides(args, "base") == {}
    combined = ab._overrides(args, "combined")
    assert combined == ab._overrides(args, "boundary+kappa+weight+nearest+clearance")
    assert combined["planner"].field_boundary
    assert (combined["information_balance"], combined["obstacle_weight"]) == (5.0, 250.0)
    assert ab._overrides(args, "nearest+clearance") == {
        "obstacle_aggregate": "nearest",
        "target_clearance_m": 0.4,
    }
    assert ab._overrides(args, "combined_gain")["target_clearance_gain"] == 2.0


@pytest.mark.parametrize("arm", ["mazes", "nearest+walls", ""])
def test_an_unknown_arm_or_option_is_refused_before_any_episode(ab: Any, arm: str, tmp_path):
    with pytest.raises(ValueError, match="Args.arms"):
        ab.main(ab.Args(arms=(arm,), out=tmp_path / "out"))
    assert not (tmp_path / "out").exists()


def test_planner_options_change_only_their_field_of_the_experts_planner(ab: Any) -> None:
    from dataclasses import replace

    from controllers.nmpfc.config import EXPERT_PLANNER

    args = ab.Args(way_clearance_m=0.3)
    assert ab._overrides(args, "way")["planner"] == replace(EXPERT_PLANNER, way_clearance_m=0.3)
    # The boundary alone keeps the expert's way clearance (it dropped it when the arms were
    # built on PlannerConfig()).
    assert ab._overrides(args, "boundary")["planner"] == EXPERT_PLANNER
