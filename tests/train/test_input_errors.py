"""Bad input to the command lines: one line and exit status 2 (a traceback only with --debug),
checked before any work; pickled policies refused unless trusted; outputs replaced atomically."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

import train.evaluation
from envs import get_scenario
from train.__main__ import main
from train.benchmark import BenchmarkArgs, benchmark
from train.demo import DemoArgs, demo
from train.errors import input_errors_reported
from train.evaluation import EvaluateArgs, evaluate

QUICK = {"policy": "zero", "time_limit_s": 0.2, "episodes": 1, "progress": False}


@pytest.mark.parametrize(
    ("argv", "message"),
    [
        (["evaluate", "--policy", "runs/missing.pt"], "no policy file at runs/missing.pt"),
        (["evaluate", "--scenario-file", "missing.json"], "no scenario file at missing.json"),
        (["evaluate", "--time-limit-s", "1e9"], "Scenario.time_limit_s"),
        (
            ["evaluate", "--time-limit-s", "3600", "--env.control-period-s", "0.01"],
            "360000 steps",
        ),
        (
            ["evaluate", "--env.control-period-s", "5", "--time-limit-s", "10"],
            "EnvConfig.physics_substeps",
        ),
    ],
)
def test_an_input_error_is_one_line_on_stderr_and_exit_status_2(capsys, argv, message):
    with pytest.raises(SystemExit) as exit_:
        main([*argv, "--episodes", "1", "--no-progress"])
    assert exit_.value.code == 2
    err = capsys.readouterr().err
    assert message in err
    assert err.count("\n") == 1 and "Traceback" not in err


def test_debug_shows_the_exception_instead(capsys):
    with pytest.raises(FileNotFoundError, match="no policy file"):
        main(["evaluate", "--policy", "runs/missing.pt", "--debug"])


@pytest.mark.parametrize(
    "error",
    [ValueError("a"), FileNotFoundError("a"), FileExistsError("a exists: choose another out")],
)
def test_every_input_error_kind_is_one_line(capsys, error):
    # FileExistsError: an output that exists and may not be replaced (rllib_ppo's --out).
    with pytest.raises(SystemExit) as exit_, input_errors_reported(debug=False):
        raise error
    assert exit_.value.code == 2
    assert capsys.readouterr().err.count("\n") == 1


def test_a_bug_keeps_its_traceback():
    with pytest.raises(KeyError), input_errors_reported(debug=False):
        raise KeyError("bug")


@pytest.mark.parametrize("kind", ["zip", "rllib_directory"])
def test_pickled_policies_are_refused_unless_trusted(tmp_path, kind):
    path = tmp_path / ("ppo.zip" if kind == "zip" else "rllib_ppo")
    if kind == "zip":
        path.write_bytes(b"PK")
    else:
        path.mkdir()
    with pytest.raises(ValueError, match="--trust-pickle"):
        evaluate(EvaluateArgs(**{**QUICK, "policy": str(path)}))
    with pytest.raises(ValueError, match="--trust-pickle"):
        benchmark(
            BenchmarkArgs(
                scenarios=("paper_wall",), policies=(f"x={path}",), out=tmp_path / "bench"
            )
        )
    # Trusted, the file is read (and found not to be a model).
    with pytest.raises((ValueError, ImportError)) as error:
        evaluate(EvaluateArgs(**{**QUICK, "policy": str(path), "trust_pickle": True}))
    assert "--trust-pickle" not in str(error.value)


def test_output_paths_are_checked_before_any_episode(tmp_path, monkeypatch):
    def never(*args, **kwargs):
        raise AssertionError("episodes ran before the output path was checked")

    monkeypatch.setattr(train.evaluation, "run_jobs", never)
    with pytest.raises(ValueError, match="--json.*is a directory"):
        evaluate(EvaluateArgs(**QUICK, json=tmp_path))
    blocker = tmp_path / "a_file"
    blocker.write_text("")
    with pytest.raises(ValueError, match="--json.*is a file"):
        evaluate(EvaluateArgs(**QUICK, json=blocker / "out.json"))
    with pytest.raises(ValueError, match="--out.*is a file"):
        benchmark(BenchmarkArgs(scenarios=("paper_wall",), policies=("zero",), out=blocker))
    with pytest.raises(ValueError, match="--out.*is a file"):
        demo(DemoArgs(out=blocker, policy="zero", gif=False, time_limit_s=0.2))


def test_a_failed_json_write_keeps_the_previous_file(tmp_path, file_size_limit_zero):
    out = tmp_path / "metrics.json"
    evaluate(EvaluateArgs(**QUICK, json=out))
    before = out.read_bytes()
    assert json.loads(before)["policy"] == "zero"
    with file_size_limit_zero(), pytest.raises(OSError):
        evaluate(EvaluateArgs(**QUICK, json=out))
    assert out.read_bytes() == before
    assert [p.name for p in tmp_path.iterdir()] == ["metrics.json"]


def test_a_failed_scenario_write_keeps_the_previous_file(tmp_path, file_size_limit_zero):
    path = tmp_path / "scenario.json"
    get_scenario("paper_wall").to_json(path)
    before = path.read_bytes()
    with file_size_limit_zero(), pytest.raises(OSError):
        get_scenario("open_field").to_json(path)
    assert path.read_bytes() == before
    assert [p.name for p in Path(tmp_path).iterdir()] == ["scenario.json"]


def test_a_negative_seed_is_refused_by_the_command_line_with_status_2(capsys):
    # tyro reports a refused dataclass itself (in a box), with the status argparse uses.
    with pytest.raises(SystemExit) as exit_:
        main(["evaluate", "--seed", "-1"])
    assert exit_.value.code == 2
    err = capsys.readouterr().err
    assert "EvaluateArgs.seed must be an integer >= 0" in err and "Traceback" not in err
