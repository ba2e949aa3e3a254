"""The learning command lines end to end with tiny budgets: collect, bc, dagger, ppo, evaluate."""

from __future__ import annotations

import dataclasses
import json
import sys
from pathlib import Path

import pytest

from baselines import BCConfig, DAggerConfig, LearnedPolicy, PPOConfig, load_demonstrations
from train.__main__ import main
from train.bc import BCArgs, bc
from train.collect import CollectArgs, collect
from train.dagger import DAggerArgs, best_iteration, dagger, iteration_checkpoint
from train.evaluation import EvaluateArgs, evaluate
from train.ppo import PPOArgs, ppo

COMMITTED_STUDENT = (
    Path(__file__).resolve().parents[2] / "docs" / "results" / "learned" / "mappo_open_field.pt"
)


@pytest.fixture(scope="module")
def demos(workdir):
    out = workdir / "demos.npz"
    summary = collect(CollectArgs(episodes=2, time_limit_s=0.8, out=out, progress=False))
    assert summary["samples"] == 2 * 20 * 2 and summary["episodes"] == 2
    return out


@pytest.fixture(scope="module")
def bc_checkpoint(workdir, demos):
    out = workdir / "bc.pt"
    summary = bc(
        BCArgs(
            demos=demos, out=out, bc=BCConfig(epochs=2), tensorboard=workdir / "tb", progress=False
        )
    )
    assert summary["epochs_run"] == 2 and summary["samples"] == 80
    assert list((workdir / "tb").glob("events.out.tfevents.*"))
    return out


def _run_main(monkeypatch, capsys, *argv):
    monkeypatch.setattr(sys, "argv", ["train", *argv])
    main()
    return capsys.readouterr().out


def test_collect_from_the_command_line(monkeypatch, capsys, tmp_path):
    out = tmp_path / "one.npz"
    printed = _run_main(
        monkeypatch, capsys, "collect", "--scenario", "open_field", "--episodes", "1",
        "--time-limit-s", "0.8", "--num-envs", "2", "--out", str(out), "--no-progress",
    )  # fmt: skip
    assert json.loads(printed)["samples"] == 20 * 3
    demos = load_demonstrations(out)
    assert set(demos.scenario.tolist()) == {"open_field"} and demos.n_episodes == 1


def test_bc_from_the_command_line(monkeypatch, capsys, demos, tmp_path):
    out = tmp_path / "cli.pt"
    printed = _run_main(
        monkeypatch, capsys, "bc", "--demos", str(demos), "--out", str(out), "--epochs", "2",
        "--architecture.hidden-sizes", "16", "16", "--no-progress",
    )  # fmt: skip
    assert json.loads(printed)["epochs_run"] == 2
    assert LearnedPolicy.load(out).architecture.hidden_sizes == (16, 16)


def test_evaluate_runs_a_trained_policy_on_the_harness(monkeypatch, capsys, bc_checkpoint):
    printed = _run_main(
        monkeypatch, capsys, "evaluate", "--policy", str(bc_checkpoint), "--episodes", "2",
        "--time-limit-s", "0.8", "--no-progress",
    )  # fmt: skip
    result = json.loads(printed)
    assert result["episodes"] == 2 and result["policy"] == str(bc_checkpoint)


def test_dagger_writes_the_student_and_the_log(workdir, demos):
    out = workdir / "dagger.pt"
    log = dagger(
        DAggerArgs(
            demos=demos,
            out=out,
            time_limit_s=0.8,
            eval_episodes=1,
            save_demos=workdir / "aggregated.npz",
            progress=False,
            dagger=DAggerConfig(iterations=1, episodes_per_iteration=1, bc=BCConfig(epochs=2)),
        )
    )
    assert [row["iteration"] for row in log["iterations"]] == [0, 1]
    assert all("success_rate" in row for row in log["iterations"])
    assert log["expert"]["success_rate"] in (0.0, 1.0)
    assert json.loads(out.with_suffix(".json").read_text()) == json.loads(json.dumps(log))
    table = out.with_suffix(".md").read_text()
    assert table.count("\n| ") == 1 + 1 + 2  # header, expert, two iterations
    assert len(load_demonstrations(workdir / "aggregated.npz")) == 80 + 40
    saved = LearnedPolicy.load(out).metadata
    assert saved["kind"] == "dagger"
    assert saved["dagger_iteration"] == log["kept_iteration"] == best_iteration(log["iterations"])
    for k in (0, 1):
        assert LearnedPolicy.load(iteration_checkpoint(out, k)).metadata["dagger_iteration"] == k


def test_best_iteration_prefers_success_then_fewer_contacts_then_more_data():
    rows = [
        {"success_rate": 0.5, "episodes_with_contact": 0},
        {"success_rate": 0.9, "episodes_with_contact": 2},
        {"success_rate": 0.9, "episodes_with_contact": 1},
        {"success_rate": 0.9, "episodes_with_contact": 1},
        {"success_rate": 0.2, "episodes_with_contact": 0},
    ]
    assert best_iteration(rows) == 3


def test_dagger_refuses_validation_seeds_among_the_training_seeds():
    with pytest.raises(ValueError, match="DAggerArgs.eval_seed"):
        DAggerArgs(eval_seed=3, eval_episodes=2)


def test_dagger_keeping_the_best_needs_validation_episodes():
    with pytest.raises(ValueError, match="keep='best'"):
        DAggerArgs(eval_episodes=0)
    DAggerArgs(eval_episodes=0, keep="last")


@pytest.mark.parametrize("suffix", [".pt", ".zip"])
def test_ppo_from_a_bc_checkpoint_then_evaluate(workdir, bc_checkpoint, suffix):
    out = workdir / f"ppo{suffix}"
    summary = ppo(
        PPOArgs(
            out=out,
            init_from=bc_checkpoint,
            time_limit_s=0.4,
            progress=False,
            ppo=PPOConfig(timesteps=32, n_steps=16, batch_size=32, n_epochs=1, num_envs=1),
        )
    )
    assert summary["timesteps"] == 32
    args = EvaluateArgs(policy=str(out), episodes=1, time_limit_s=0.4, progress=False)
    if suffix == ".zip":
        # SB3's model is a pickle: refused unless trusted.
        with pytest.raises(ValueError, match="--trust-pickle"):
            evaluate(args)
        args = dataclasses.replace(args, trust_pickle=True)
    assert evaluate(args)["episodes"] == 1


def test_help_lists_the_learning_commands(monkeypatch, capsys):
    with pytest.raises(SystemExit):
        _run_main(monkeypatch, capsys, "--help")
    printed = capsys.readouterr().out
    for command in ("collect", "bc", "dagger", "ppo"):
        assert command in printed


def test_stochastic_evaluation_draws_actions_and_repeats_bit_for_bit():
    """``--stochastic`` plays draws from a learned policy's distribution, seeded per episode."""
    args = EvaluateArgs(
        policy=str(COMMITTED_STUDENT),
        scenario="open_field",
        episodes=1,
        time_limit_s=0.4,
        progress=False,
    )
    mode = evaluate(args)
    drawn = evaluate(dataclasses.replace(args, stochastic=True))
    again = evaluate(dataclasses.replace(args, stochastic=True))
    assert drawn["stochastic"] and not mode["stochastic"]
    assert drawn["distance_error_m"] == again["distance_error_m"]
    assert drawn["path_at_rest_m"] == again["path_at_rest_m"]
    assert drawn["path_at_rest_m"] != mode["path_at_rest_m"]
