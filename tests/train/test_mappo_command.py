"""``python -m train mappo`` at a tiny budget: the student, the curves, and evaluation of it."""

from __future__ import annotations

import csv

import pytest
import torch

from baselines import LearnedPolicy
from baselines.mappo import MAPPOConfig
from train.evaluation import EvaluateArgs, evaluate
from train.mappo import CURVE_COLUMNS, MAPPOArgs, mappo

TINY = MAPPOConfig(
    critic_input="observation",
    num_envs=2,
    n_steps=16,
    n_epochs=1,
    num_minibatches=2,
    total_robot_steps=3 * 2 * 2 * 16,
)


def test_mappo_writes_a_student_and_its_learning_curve(tmp_path):
    out = tmp_path / "ippo.pt"
    summary = mappo(
        MAPPOArgs(
            out=out,
            mappo=TINY,
            eval_every=64,
            eval_episodes=1,
            time_limit_s=1.0,
            progress=False,
        )
    )
    assert summary["algorithm"] == "ippo" and summary["robot_steps"] == 3 * 64
    assert LearnedPolicy.load(out).metadata["kind"] == "ippo"
    curves = tmp_path / "curves_paper_wall"
    with open(curves.with_suffix(".csv")) as handle:
        rows = list(csv.DictReader(handle))
    # At the start, after each of the first two of three iterations, and at the end.
    assert [int(r["robot_steps"]) for r in rows] == [0, 64, 128, 192]
    assert set(rows[0]) == set(CURVE_COLUMNS)
    assert all(0.0 <= float(r["success_rate"]) <= 1.0 for r in rows)
    assert curves.with_suffix(".png").stat().st_size > 10_000
    with open(tmp_path / "curves_paper_wall_iterations.csv") as handle:
        assert len(list(csv.DictReader(handle))) == 3
    # Every evaluated actor is kept, named by its robot-steps; the last one is the student.
    kept = sorted((tmp_path / "curves_paper_wall_checkpoints").iterdir())
    assert [p.name for p in kept] == [f"{steps:010d}.pt" for steps in (0, 64, 128, 192)]
    last, final = LearnedPolicy.load(kept[-1]), LearnedPolicy.load(out)
    assert all(
        torch.equal(value, final.policy.state_dict()[key])
        for key, value in last.policy.state_dict().items()
    )
    assert LearnedPolicy.load(kept[1]).metadata["robot_steps"] == 64
    result = evaluate(EvaluateArgs(policy=str(out), episodes=1, time_limit_s=1.0, progress=False))
    assert result["episodes"] == 1


@pytest.mark.parametrize(
    "field, value", [("eval_every", 0), ("eval_episodes", -1), ("out", "x.zip")]
)
def test_bad_arguments_are_refused_by_name(field, value, tmp_path):
    from pathlib import Path

    if field == "out":
        value = Path(value)
    with pytest.raises(ValueError, match=f"MAPPOArgs.{field}"):
        MAPPOArgs(**{field: value})
