"""The planner in the expert's loop: narrow_door's doorway (1.0 m clear, inside the obstacle
term's reach of both jambs) is no longer where the robots stop."""

from __future__ import annotations

from train.evaluation import EvaluateArgs, evaluate

VALIDATION_SEED = 500_000_000


def test_the_expert_passes_the_narrow_door_without_contact() -> None:
    result = evaluate(
        EvaluateArgs(
            policy="nmpfc",
            scenario="narrow_door",
            start_jitter_m=0.3,
            episodes=1,
            seed=VALIDATION_SEED,
            progress=False,
        )
    )
    assert result["success_rate"] == 1.0, result["missed"]
    assert result["episodes_with_contact"] == 0
