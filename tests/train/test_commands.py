"""The train command lines, end to end with tiny budgets, and the metrics they report."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from train.ablation import AblationArgs, ablation, variants
from train.demo import DemoArgs, _first_step_knowledge, demo
from train.evaluation import EvaluateArgs, evaluate
from train.metrics import EpisodeRecord

REQUIRED_KEYS = {
    "success_rate",
    "contacts",
    "episodes_with_contact",
    "time_to_converge_s",
    "distance_error_m",
    "logdet_cov_mean",
    "target_seen_fraction",
    "action_time_ms",
    "episodes",
}


@pytest.mark.parametrize("policy", ["zero", "random", "apf", "nmpfc"])
def test_evaluate_gives_the_same_keys_for_every_policy(policy, tmp_path):
    out = tmp_path / "eval.json"
    result = evaluate(
        EvaluateArgs(
            policy=policy,
            scenario="paper_wall",
            episodes=2,
            time_limit_s=0.8,
            json=out,
            progress=False,
        )
    )
    assert REQUIRED_KEYS <= set(result)
    assert set(result["contacts"]) == {"robot_obstacle", "robot_robot", "robot_target"}
    assert set(result["time_to_converge_s"]) == {"mean", "median"}
    assert set(result["action_time_ms"]) == {"median", "p95"}
    assert json.loads(out.read_text()) == result
    assert result["episodes"] == 2
    # No --start-jitter-m: the scenario's own start perturbation, recorded as such.
    assert result["start_jitter_m"] == 0.0


def _expert_succeeds_in_every_episode(**args: Any) -> dict[str, Any]:
    """The expert's evaluation with ``args``, from starts jittered by 0.3 m, checked to converge
    in every episode with no contact."""
    result = evaluate(EvaluateArgs(policy="nmpfc", start_jitter_m=0.3, progress=False, **args))
    assert result["start_jitter_m"] == 0.3
    assert result["success_rate"] == 1.0, result["missed"]
    assert result["episodes_with_contact"] == 0
    return result


def test_the_expert_reaches_its_goal_in_open_field():
    # Seeds used neither for tuning (5e8 + k) nor for the reported tables (1000 + k, 1e9 + k).
    result = _expert_succeeds_in_every_episode(
        scenario="open_field", episodes=5, seed=7000, time_limit_s=10.0
    )
    assert result["time_to_converge_s"]["median"] < 6.0
    # Standing still around the still ball once there.
    assert result["path_at_rest_m"]["max"] < 0.5


def test_the_expert_follows_a_moving_ball():
    result = _expert_succeeds_in_every_episode(
        scenario="ball_waypoints", n_robots=2, episodes=3, seed=1000, time_limit_s=12.0
    )
    assert result["cov_efficiency"]["mean"] >= 0.9


def test_zero_policy_never_converges_on_paper_wall():
    result = evaluate(EvaluateArgs(policy="zero", episodes=1, time_limit_s=2.0, progress=False))
    assert result["success_rate"] == 0.0
    assert result["failed_seeds"] == [0]


def test_evaluate_takes_env_config_options_from_the_command_line(tmp_path):
    out = tmp_path / "eval.json"
    completed = subprocess.run(
        [
            sys.executable,
            "-m",
            "train",
            "evaluate",
            "--policy",
            "zero",
            "--episodes",
            "1",
            "--time-limit-s",
            "0.4",
            "--env.rtdb.drop-probability",
            "0.5",
            "--env.sensor.range-m",
            "1.0",
            "--json",
            str(out),
            "--no-progress",
        ],
        capture_output=True,
        text=True,
        check=True,
    )
    assert json.loads(out.read_text())["episodes"] == 1
    assert "success_rate" in completed.stdout


def test_bad_options_give_clear_errors():
    with pytest.raises(ValueError, match="episodes"):
        EvaluateArgs(episodes=0)
    with pytest.raises(ValueError, match="unknown policy"):
        evaluate(EvaluateArgs(policy="no-such-policy", episodes=1, progress=False))
    with pytest.raises(ValueError, match="unknown scenario"):
        evaluate(EvaluateArgs(scenario="nowhere", episodes=1, progress=False))


def test_demo_writes_the_paper_figures(tmp_path):
    result = demo(DemoArgs(out=tmp_path, time_limit_s=2.0, gif_every=10))
    for name in ("trajectories.png", "cost_terms.png", "distance_det.png", "episode.gif"):
        assert (tmp_path / name).stat().st_size > 1000, name
    summary = json.loads((tmp_path / "summary.json").read_text())
    assert summary == json.loads(json.dumps(result))
    # Robot 1 starts behind the wall, so its obstacle term is non-zero early.
    assert summary["obstacle_term_robot_1"]["max"] > 0
    assert summary["merged_covariance_det"]["final"] < summary["merged_covariance_det"]["initial"]


def test_ablation_writes_a_row_per_variant(tmp_path):
    rows = ablation(AblationArgs(episodes=1, time_limit_s=0.4, out=tmp_path, progress=False))
    assert [r["variant"] for r in rows] == [v.name for v in variants()]
    table = (tmp_path / "ablation.md").read_text()
    assert table.count("\n| ") == len(rows) + 1
    assert len(json.loads((tmp_path / "ablation.json").read_text())) == len(rows)


def test_evaluation_is_deterministic():
    args = EvaluateArgs(
        policy="nmpfc", episodes=1, time_limit_s=1.0, progress=False, start_jitter_m=0.3, seed=4
    )
    first, second = evaluate(args), evaluate(args)
    for key in ("logdet_cov_mean", "min_obstacle_clearance_m", "min_mate_clearance_m"):
        assert first[key] == second[key]


def test_module_entry_point_help_lists_the_commands():
    from train.__main__ import COMMANDS

    completed = subprocess.run(
        [sys.executable, "-m", "train", "--help"], capture_output=True, text=True, check=True
    )
    assert completed.stdout.startswith("usage: python -m train ")
    for name in COMMANDS:
        assert f"\n  {name} " in completed.stdout


def test_help_imports_no_command_module():
    # What keeps --help fast: neither torch, SB3, matplotlib nor our env is loaded to list commands.
    script = (
        "import sys; from train.__main__ import main\n"
        "try:\n    main(['--help'])\nexcept SystemExit:\n    pass\n"
        "heavy = ('torch', 'stable_baselines3', 'matplotlib', 'envs')\n"
        "print([m for m in heavy if m in sys.modules])"
    )
    completed = subprocess.run([sys.executable, "-c", script], capture_output=True, text=True)
    assert completed.stdout.strip().splitlines()[-1] == "[]", completed.stdout


def test_every_command_has_its_class_function_and_summary():
    import importlib

    from train.__main__ import COMMANDS, summary_line

    for name, command in COMMANDS.items():
        module = importlib.import_module(command.module)
        assert callable(getattr(module, command.function)), name
        assert summary_line(command) == getattr(module, command.args_class).__doc__.splitlines()[
            0
        ].replace("``", ""), name


def test_unknown_command_exits_2_naming_the_commands():
    completed = subprocess.run(
        [sys.executable, "-m", "train", "evaluat"], capture_output=True, text=True
    )
    assert completed.returncode == 2
    assert "unknown command 'evaluat'" in completed.stderr and "evaluate" in completed.stderr


def test_console_script_usage_reads_as_the_command(monkeypatch, capsys):
    from train.__main__ import main

    monkeypatch.setattr(sys, "argv", ["/usr/local/bin/nmpfc-tracking", "--help"])
    with pytest.raises(SystemExit) as stop:
        main()
    assert stop.value.code == 0
    assert capsys.readouterr().out.startswith("usage: nmpfc-tracking [-h] COMMAND")


def test_a_foreign_envs_package_is_named(tmp_path, monkeypatch):
    import train

    (tmp_path / "envs").mkdir()
    (tmp_path / "envs" / "__init__.py").write_text("print('someone else')\n")
    monkeypatch.syspath_prepend(str(tmp_path))
    monkeypatch.delitem(sys.modules, "envs", raising=False)
    with pytest.raises(ImportError, match=r"'envs' is taken by .*envs/__init__.py"):
        train.check_package_names()


def test_evaluate_writes_an_mp4_of_the_first_episode(tmp_path):
    import imageio.v2 as imageio

    out = tmp_path / "video" / "first.mp4"
    result = evaluate(
        EvaluateArgs(policy="zero", episodes=2, time_limit_s=0.4, video=out, progress=False)
    )
    assert result["video_frames"] == 11  # the reset and 10 steps
    reader = imageio.get_reader(out)
    assert reader.count_frames() == 11
    assert reader.get_meta_data()["fps"] == 25
    with pytest.raises(ValueError, match="EvaluateArgs.video"):
        EvaluateArgs(video=Path("clip.gif"))


def test_scenario_file_is_accepted(tmp_path):
    from envs import get_scenario

    path = tmp_path / "scene.json"
    get_scenario("open_field", time_limit_s=0.4).to_json(path)
    result = evaluate(
        EvaluateArgs(policy="zero", scenario_file=Path(path), episodes=1, progress=False)
    )
    assert result["scenario"] == "open_field"
    assert np.isfinite(result["logdet_cov_mean"])


@pytest.mark.parametrize(
    ("first_step", "title"),
    [
        ([False, True], "robot 1 knows the ball through the RTDB from the first step"),
        ([True, False], "robot 1 sees the ball from the first step"),
        ([False, False], "nobody sees the ball at first"),
    ],
)
def test_the_trajectory_title_says_who_sees_the_ball_at_first(first_step, title):
    # lost_ball's figure once claimed robot 1 knew the ball through the RTDB from t = 0.
    record = EpisodeRecord(scenario="x", seed=0, period_s=0.1)
    record.visible.append(np.array(first_step))
    assert _first_step_knowledge(record) == title
