"""The Ray backend gives what the local backend gives, and re-runs episodes whose worker died.

Runs on a local Ray with 2 CPUs. Skipped without the ``ray`` extra (``make test-ray`` runs it).
"""

from __future__ import annotations

import hashlib
import json
import os
import sys
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest

ray = pytest.importorskip(
    "ray", reason="Ray is in the optional extra: pip install -e '.[ray]' (make test-ray runs it)"
)

from baselines import BCConfig, DAggerConfig, LearnedPolicy, load_demonstrations  # noqa: E402
from controllers import NMPFC  # noqa: E402
from envs import EnvConfig, get_scenario  # noqa: E402
from train.__main__ import main  # noqa: E402
from train.backends import BackendOptions, run_jobs  # noqa: E402
from train.bc import BCArgs, bc  # noqa: E402
from train.benchmark import BenchmarkArgs, benchmark  # noqa: E402
from train.collect import CollectArgs, collect, roll_out_on  # noqa: E402
from train.dagger import DAggerArgs, dagger  # noqa: E402
from train.evaluation import EvaluateArgs, PolicySource, evaluate  # noqa: E402

# The workers rebuild this module's functions from their code, not by importing the test file.
ray.cloudpickle.register_pickle_by_value(sys.modules[__name__])

RAY = BackendOptions(backend="ray")
TIMING = "action_time_ms"
"""The one wall-clock entry of the evaluation JSON: it differs between any two runs."""


@pytest.fixture(scope="module", autouse=True)
def local_ray():
    ray.init(num_cpus=2, include_dashboard=False, logging_level="WARNING")
    yield
    ray.shutdown()


@pytest.fixture(scope="module")
def student(workdir):
    """A student behaviour-cloned on four short expert episodes."""
    demos = workdir / "demos.npz"
    collect(CollectArgs(episodes=4, time_limit_s=0.8, out=demos, progress=False))
    out = workdir / "bc.pt"
    bc(BCArgs(demos=demos, out=out, bc=BCConfig(epochs=3), progress=False))
    return out


def _without_timing(result):
    assert result[TIMING]["median"] > 0
    return {key: value for key, value in result.items() if key != TIMING}


def _sha256(path):
    return hashlib.sha256(Path(path).read_bytes()).hexdigest()


@pytest.mark.parametrize("policy", ["nmpfc", "apf", "student"])
def test_evaluate_gives_the_local_json(policy, student, tmp_path):
    args = EvaluateArgs(
        policy=str(student) if policy == "student" else policy,
        scenario="open_field",
        episodes=4,
        seed=30,
        time_limit_s=2.0,
        start_jitter_m=0.3,
        progress=False,
        json=tmp_path / "local.json",
    )
    local = evaluate(args)
    remote = evaluate(replace(args, backend=RAY, json=tmp_path / "ray.json"))
    assert _without_timing(remote) == _without_timing(local)
    assert local["episodes"] == 4
    written = [json.loads((tmp_path / f"{name}.json").read_text()) for name in ("ray", "local")]
    assert _without_timing(written[0]) == _without_timing(written[1])


def test_collect_writes_the_local_file_byte_for_byte(tmp_path):
    args = CollectArgs(
        scenario="paper_wall", episodes=5, num_envs=2, time_limit_s=0.8, progress=False
    )
    local = collect(replace(args, out=tmp_path / "local.npz"))
    remote = collect(replace(args, out=tmp_path / "ray.npz", backend=RAY))
    assert _sha256(tmp_path / "ray.npz") == _sha256(tmp_path / "local.npz")
    assert remote["samples"] == local["samples"] == 5 * 20 * 2
    demos = load_demonstrations(tmp_path / "ray.npz")
    assert demos.n_episodes == 5 and list(np.unique(demos.seed)) == [0, 1, 2, 3, 4]


def test_dagger_trains_the_local_students(workdir, tmp_path):
    args = DAggerArgs(
        demos=workdir / "demos.npz",
        time_limit_s=0.8,
        eval_episodes=2,
        progress=False,
        dagger=DAggerConfig(
            iterations=1, episodes_per_iteration=3, beta0=0.5, num_envs=2, bc=BCConfig(epochs=2)
        ),
    )
    local = dagger(replace(args, out=tmp_path / "local" / "dagger.pt"))
    remote = dagger(replace(args, out=tmp_path / "ray" / "dagger.pt", backend=RAY))
    for log in (local, remote):
        for key in ("seconds", "checkpoint"):
            log.pop(key)
        for row in log["iterations"]:
            row.pop("seconds", None)
    assert remote == local
    first = LearnedPolicy.load(tmp_path / "local" / "dagger_iterations" / "iteration_1.pt")
    second = LearnedPolicy.load(tmp_path / "ray" / "dagger_iterations" / "iteration_1.pt")
    for name, tensor in first.policy.state_dict().items():
        assert np.array_equal(tensor.numpy(), second.policy.state_dict()[name].numpy()), name


def test_benchmark_gives_the_local_rows(student, tmp_path):
    args = BenchmarkArgs(
        scenarios=("paper_wall",),
        policies=("nmpfc", f"bc={student}"),
        episodes=2,
        time_limit_s=1.0,
        progress=False,
    )
    local = benchmark(replace(args, out=tmp_path / "local"))
    remote = benchmark(replace(args, out=tmp_path / "ray", backend=RAY))
    assert [_without_timing(r) for r in remote["rows"]] == [
        _without_timing(r) for r in local["rows"]
    ]
    assert (tmp_path / "ray" / "benchmark.md").is_file()


class _DiesOnce:
    """NMPFC controllers whose worker process dies at step 5 of episode ``seed``, first time."""

    def __init__(self, seed: int, marker: Path) -> None:
        self.seed = seed
        self.marker = marker

    def __call__(self, env):
        return {
            agent: _Dying(NMPFC.from_env(env), self.seed, self.marker)
            for agent in env.possible_agents
        }


class _Dying:
    def __init__(self, inner, seed, marker):
        self.inner, self.seed, self.marker, self.episode, self.steps = inner, seed, marker, 0, 0

    def reset(self, seed=None):
        self.inner.reset(seed)
        self.episode, self.steps = seed, 0

    def predict(self, observation, deterministic=True):
        self.steps += 1
        # reset() receives the episode seed plus 7919 * the agent's position.
        if self.episode == self.seed and self.steps == 5 and not self.marker.exists():
            self.marker.write_text(str(os.getpid()))
            os._exit(1)
        return self.inner.predict(observation, deterministic=deterministic)


def test_an_episode_whose_worker_dies_is_run_again_and_counted_once(tmp_path):
    args = EvaluateArgs(
        policy="nmpfc", scenario="paper_wall", episodes=3, seed=20, time_limit_s=1.0,
        start_jitter_m=0.3, progress=False,
    )  # fmt: skip
    local = evaluate(args)
    marker = tmp_path / "died"
    dying = PolicySource("nmpfc", factory=_DiesOnce(21, marker))
    remote = evaluate(replace(args, backend=RAY), dying)
    # A worker did die in episode 21 (seed 21) and the episode was played again, whole.
    assert marker.exists() and int(marker.read_text()) != os.getpid()
    assert _without_timing(remote) == _without_timing(local)
    assert remote["episodes"] == 3


def _square_or_die(marker_dir: Path, job: int) -> int:
    marker = marker_dir / f"attempt_{job}_{os.getpid()}"
    marker.touch()
    if job == 2 and len(list(marker_dir.glob("attempt_2_*"))) == 1:
        os._exit(1)
    return job * job


def test_results_come_back_in_job_order_once_each(tmp_path):
    squares = run_jobs(_square_or_die, tmp_path, list(range(6)), RAY)
    assert squares == [k * k for k in range(6)]
    assert len(list(tmp_path.glob("attempt_2_*"))) == 2


def test_without_retries_a_dead_worker_is_an_error_and_nothing_is_written(tmp_path):
    marker = tmp_path / "died"
    args = EvaluateArgs(
        policy="nmpfc", scenario="paper_wall", episodes=2, seed=20, time_limit_s=1.0,
        progress=False, json=tmp_path / "result.json",
        backend=BackendOptions(backend="ray", ray_max_retries=0),
    )  # fmt: skip
    with pytest.raises(ray.exceptions.RayError):
        evaluate(args, PolicySource("nmpfc", factory=_DiesOnce(21, marker)))
    assert marker.exists() and not (tmp_path / "result.json").exists()


def test_bad_rollout_arguments_are_refused_before_any_task(tmp_path):
    scenario = get_scenario("paper_wall", time_limit_s=0.4)
    with pytest.raises(ValueError, match=r"beta must lie in \[0, 1\]"):
        roll_out_on(RAY, scenario, EnvConfig(), [0, 1], beta=2.0)
    with pytest.raises(ValueError, match="num_envs must be at least 1"):
        roll_out_on(RAY, scenario, EnvConfig(), [0, 1], num_envs=0)
    with pytest.raises(ValueError, match="seeds must name at least one episode"):
        roll_out_on(RAY, scenario, EnvConfig(), [])


def test_the_command_line_takes_the_backend(monkeypatch, capsys, tmp_path):
    out = tmp_path / "demos.npz"
    monkeypatch.setattr(
        sys, "argv",
        ["train", "collect", "--episodes", "2", "--time-limit-s", "0.4", "--num-envs", "1",
         "--out", str(out), "--no-progress", "--backend", "ray", "--ray-max-retries", "1"],
    )  # fmt: skip
    main()
    # The summary is the command's last output; Ray's driver may print its own lines before
    # it (a worker that died and was retried, under load), which are not the command's.
    printed = capsys.readouterr().out
    summary = printed[printed.rindex("\n{\n") + 1 :] if not printed.startswith("{") else printed
    assert json.loads(summary)["episodes"] == 2
    assert load_demonstrations(out).n_episodes == 2
