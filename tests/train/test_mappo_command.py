"""``python -m train mappo`` at a tiny budget: the student, the curves, and evaluation of it."""

from __future__ import annotations

import csv

import pytest
import torch

from baselines import LearnedPolicy
from baselines.mappo import MAPPOConfig
from train.evaluation import EvaluateArgs, evaluate
from train.mappo import CURVE_COLUMNS, MAPPOArgs, kept_evaluation, mappo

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
            keep="last",
        )
    )
    assert summary["algorithm"] == "ippo" and summary["robot_steps"] == 3 * 64
    assert summary["kept_robot_steps"] == 3 * 64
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


def _evaluation(steps, success, contact):
    return {"robot_steps": steps, "success_rate": success, "episodes_with_contact_share": contact}


def test_keep_best_chooses_by_success_then_contacts_then_later_and_never_the_start():
    rows = [
        _evaluation(0, 1.0, 0.0),  # the start (a BC student, say): never kept
        _evaluation(64, 0.5, 0.2),
        _evaluation(128, 0.5, 0.1),
        _evaluation(192, 0.5, 0.1),
        _evaluation(256, 0.4, 0.0),
    ]
    assert kept_evaluation(rows, "best")["robot_steps"] == 192
    assert kept_evaluation(rows, "last")["robot_steps"] == 256
    rows[1]["success_rate"] = 0.9
    assert kept_evaluation(rows, "best")["robot_steps"] == 64


def test_keep_best_writes_the_best_evaluated_actor_byte_for_byte(tmp_path, monkeypatch):
    # Validation scores made up in order of evaluation, so that the best actor is the second.
    import train.mappo as command

    scores = iter([0.0, 1.0, 0.0, 0.0])

    def made_up_measure(*args, **kwargs):
        def measure(student):
            return {
                "success_rate": next(scores),
                "episodes_with_contact": 0,
                "distance_error_m": 0.1,
            }

        return measure

    monkeypatch.setattr(command, "seeds_measure", made_up_measure)
    out = tmp_path / "mappo.pt"
    summary = mappo(
        MAPPOArgs(
            out=out, mappo=TINY, eval_every=64, eval_episodes=1, time_limit_s=1.0, progress=False
        )
    )
    assert summary["kept_robot_steps"] == 64 and summary["kept_validation_success_rate"] == 1.0
    chosen = tmp_path / "curves_paper_wall_checkpoints" / f"{64:010d}.pt"
    assert out.read_bytes() == chosen.read_bytes()
    assert LearnedPolicy.load(out).metadata["robot_steps"] == 64


@pytest.mark.parametrize(
    "field, value", [("eval_every", 0), ("eval_episodes", -1), ("out", "x.zip"), ("keep", "first")]
)
def test_bad_arguments_are_refused_by_name(field, value, tmp_path):
    from pathlib import Path

    if field == "out":
        value = Path(value)
    with pytest.raises(ValueError, match=f"MAPPOArgs.{field}"):
        MAPPOArgs(**{field: value})
