"""RLlib multi-agent PPO: a tiny run trains, checkpoints, loads as controllers and evaluates."""

from __future__ import annotations

import dataclasses
import json
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
import torch

pytest.importorskip(
    "ray.rllib",
    reason="Ray/RLlib are in the optional extra: pip install -e '.[ray]' (make test-ray)",
)

import ray  # noqa: E402
from ray.rllib.core.rl_module.rl_module import RLModule  # noqa: E402

from baselines.rllib import (  # noqa: E402
    RLLIB_METADATA_FILE,
    RLlibPolicy,
    RLlibPPOConfig,
    load_rllib_policy,
    train_rllib_ppo,
)
from envs import EnvConfig, get_scenario, target_tracking_v3  # noqa: E402
from train.__main__ import main  # noqa: E402
from train.backends import BackendOptions  # noqa: E402
from train.benchmark import BenchmarkArgs, benchmark  # noqa: E402
from train.evaluation import EvaluateArgs, evaluate, make_controllers  # noqa: E402
from train.rllib_ppo import RLlibPPOArgs  # noqa: E402

SCENARIO = get_scenario("paper_wall", time_limit_s=0.8)  # 20 steps
TINY = RLlibPPOConfig(
    iterations=2, train_batch_size=40, minibatch_size=20, num_epochs=1, hidden_sizes=(16, 16)
)
REPO = Path(__file__).resolve().parents[2]


@pytest.fixture(scope="module")
def ray_session():
    ray.init(num_cpus=1, include_dashboard=False)
    yield
    ray.shutdown()


@pytest.fixture(scope="module")
def shared(ray_session, tmp_path_factory):
    out = tmp_path_factory.mktemp("rllib") / "shared"
    return out, train_rllib_ppo(SCENARIO, EnvConfig(), TINY, out)


@pytest.fixture(scope="module")
def observations():
    env = target_tracking_v3.parallel_env(scenario=SCENARIO)
    rng = np.random.default_rng(0)
    obs, _ = env.reset(seed=0)
    rows = []
    for _ in range(5):
        rows.extend(obs.values())
        obs, *_ = env.step({a: rng.uniform(-1, 1, 3) for a in env.agents})
    return np.stack(rows).astype(np.float32)


def _module(checkpoint: Path, module_id: str) -> RLModule:
    return RLModule.from_checkpoint(checkpoint / "learner_group/learner/rl_module" / module_id)


def test_a_tiny_run_trains_and_writes_a_checkpoint(shared):
    out, summary = shared
    assert summary["iterations"] == 2 and summary["out"] == str(out)
    assert summary["env_steps"] == 2 * 40 and summary["timesteps"] == 2 * 40 * 2
    returns = summary["episode_return_mean"]
    assert len(returns) == 2 and all(r is not None and np.isfinite(r) for r in returns)
    metadata = json.loads((out / RLLIB_METADATA_FILE).read_text())
    assert metadata["scenario"] == "paper_wall" and metadata["policies"] == "shared"
    layout = target_tracking_v3.parallel_env(scenario=SCENARIO).layout
    assert metadata["layout"] == layout.describe()
    assert metadata["layout"]["version"] == 1 and metadata["layout"]["size"] == 140
    assert metadata["agent_to_module"] == {"robot_0": "shared", "robot_1": "shared"}
    assert metadata["episode_return_mean"] == returns and metadata["iterations"] == 2


def test_one_seed_trains_the_same_weights(shared, tmp_path):
    out, summary = shared
    threads, deterministic = torch.get_num_threads(), torch.are_deterministic_algorithms_enabled()
    again = train_rllib_ppo(SCENARIO, EnvConfig(), TINY, tmp_path / "again")
    # RLlib's seeding switches deterministic algorithms on; both settings are given back.
    assert torch.get_num_threads() == threads
    assert torch.are_deterministic_algorithms_enabled() == deterministic
    assert again["episode_return_mean"] == summary["episode_return_mean"]
    first, second = (
        _module(out, "shared").state_dict(),
        _module(tmp_path / "again", "shared").state_dict(),
    )
    for name, tensor in first.items():
        torch.testing.assert_close(second[name], tensor, rtol=0, atol=0, msg=name)


def test_the_shared_module_acts_like_its_rlmodule(shared, observations):
    out, _ = shared
    controllers = load_rllib_policy(
        out, target_tracking_v3.parallel_env(scenario=SCENARIO), trust_pickle=True
    )
    assert set(controllers) == {"robot_0", "robot_1"}
    policy = controllers["robot_0"]
    assert policy is controllers["robot_1"] and isinstance(policy, RLlibPolicy)
    actions, state = policy.predict(observations)
    assert state is None and actions.shape == (len(observations), 3)
    assert actions.dtype == np.float32 and np.all(np.abs(actions) <= 1.0)
    np.testing.assert_array_equal(policy.predict(observations)[0], actions)
    rows = np.stack([policy.predict(row)[0] for row in observations])
    np.testing.assert_array_equal(rows, actions)
    # Independently: the module's forward_inference, the Gaussian mean (first half), clipped.
    module = _module(out, "shared")
    mean = _means(module, observations)
    np.testing.assert_array_equal(actions, mean)
    # Torch rounds a batched product differently, which the policy avoids by going row by row.
    with torch.no_grad():
        batched = module.forward_inference({"obs": torch.from_numpy(observations)})
    np.testing.assert_allclose(batched["action_dist_inputs"][:, :3], mean, rtol=0, atol=1e-6)
    # Larger policy weights drive some means past the bounds: the actions are clipped there.
    with torch.no_grad():
        for parameter in policy.module.pi.parameters():
            parameter.mul_(100.0)
    mean = _means(policy.module, observations)
    assert np.any(np.abs(mean) > 1.0)
    np.testing.assert_array_equal(policy.predict(observations)[0], np.clip(mean, -1.0, 1.0))


def _means(module, observations):
    with torch.no_grad():
        return np.concatenate(
            [
                module.forward_inference({"obs": torch.from_numpy(row[None])})[
                    "action_dist_inputs"
                ][:, :3].numpy()
                for row in observations
            ]
        )


def test_stochastic_actions_follow_the_seed(shared, observations):
    out, _ = shared
    env = target_tracking_v3.parallel_env(scenario=SCENARIO)
    policy = load_rllib_policy(out, env, trust_pickle=True)["robot_0"]
    policy.reset(3)
    first = policy.predict(observations, deterministic=False)[0]
    policy.reset(3)
    np.testing.assert_array_equal(policy.predict(observations, deterministic=False)[0], first)
    assert np.all(np.abs(first) <= 1.0)
    assert not np.array_equal(first, policy.predict(observations)[0])
    with pytest.raises(ValueError, match="observation row 1 holds NaN"):
        policy.predict(np.stack([observations[0], np.full(140, np.nan, np.float32)]))
    with pytest.raises(ValueError, match="expected an observation"):
        policy.predict(observations[:, :10])


def test_evaluate_runs_the_checkpoint_on_the_harness_locally_and_on_ray(shared):
    out, _ = shared
    args = EvaluateArgs(
        policy=str(out), episodes=2, time_limit_s=0.8, progress=False, trust_pickle=True
    )
    local = evaluate(args)
    assert local["episodes"] == 2 and local["policy"] == str(out)
    # Ray tasks receive the checkpoint directory packed with the setup.
    on_ray = evaluate(dataclasses.replace(args, backend=BackendOptions(backend="ray")))
    for result in (local, on_ray):
        del result["action_time_ms"]  # wall-clock: differs between any two runs
    assert on_ray == local


def test_the_benchmark_takes_a_checkpoint_directory(shared, tmp_path):
    out, _ = shared
    args = BenchmarkArgs(
        scenarios=("paper_wall",),
        policies=("zero", f"rllib_ppo={out}"),
        trust_pickle=True,
        episodes=1,
        time_limit_s=0.8,
        progress=False,
        out=tmp_path,
    )
    report = benchmark(args)
    row = report["rows"][1]
    assert row["policy"] == "rllib_ppo" and row["source"] == str(out)
    assert report["policies"][1]["training"]["kind"] == "rllib_ppo"
    assert "rllib_ppo" in (tmp_path / "benchmark.md").read_text()
    with pytest.raises(FileNotFoundError, match="no policy file at rllib_ppo"):
        benchmark(dataclasses.replace(args, policies=(f"rllib_ppo={tmp_path / 'missing'}",)))


def test_per_robot_from_the_command_line(ray_session, tmp_path, monkeypatch, capsys):
    out = tmp_path / "per_robot"
    monkeypatch.setattr(
        sys, "argv",
        ["train", "rllib_ppo", "--scenario", "paper_wall", "--time-limit-s", "0.8",
         "--iterations", "2", "--train-batch-size", "40", "--minibatch-size", "20",
         "--num-epochs", "1", "--hidden-sizes", "16", "16", "--policies", "per_robot",
         "--out", str(out), "--no-progress"],
    )  # fmt: skip
    main()
    summary = json.loads(capsys.readouterr().out)
    assert summary["modules"] == ["robot_0", "robot_1"] and summary["iterations"] == 2
    env = target_tracking_v3.parallel_env(scenario=SCENARIO)
    controllers = make_controllers(str(out), env, trust_pickle=True)
    assert controllers["robot_0"] is not controllers["robot_1"]
    assert [c.metadata["module_id"] for c in controllers.values()] == ["robot_0", "robot_1"]
    obs, _ = env.reset(seed=0)
    first, second = (controllers[a].predict(obs["robot_0"])[0] for a in ("robot_0", "robot_1"))
    assert not np.array_equal(first, second)
    three = target_tracking_v3.parallel_env(scenario=get_scenario("team_of_n", n_robots=3))
    with pytest.raises(
        ValueError, match=r"agent_to_module has no module for agent\(s\) \['robot_2'\]"
    ):
        load_rllib_policy(out, three)
    # A shared module serves any team with the same observation layout.
    shared_out = tmp_path / "shared"
    train_rllib_ppo(SCENARIO, EnvConfig(), TINY, shared_out)
    assert set(load_rllib_policy(shared_out, three, trust_pickle=True)) == {
        "robot_0",
        "robot_1",
        "robot_2",
    }


def test_another_layout_or_directory_is_refused(shared, tmp_path):
    out, _ = shared
    small = target_tracking_v3.parallel_env(scenario=SCENARIO, config=EnvConfig(max_team_size=4))
    with pytest.raises(ValueError, match=r"trained for observation size 140 \(max_team_size=8"):
        load_rllib_policy(out, small)
    env = target_tracking_v3.parallel_env(scenario=SCENARIO)
    with pytest.raises(ValueError, match=f"no {RLLIB_METADATA_FILE}: not an RLlib checkpoint"):
        make_controllers(str(tmp_path), env, trust_pickle=True)
    with pytest.raises(FileNotFoundError, match="no RLlib checkpoint directory"):
        load_rllib_policy(tmp_path / "missing", env)
    metadata = json.loads((out / RLLIB_METADATA_FILE).read_text())
    for key, value, message in [
        ("policies", "both", "policies must be one of"),
        ("format_version", 2, "format_version 2"),
        ("layout", {"max_team_size": 8, "max_obstacles": 8, "size": 99}, "layout entry says"),
    ]:
        bad = tmp_path / key
        bad.mkdir()
        (bad / RLLIB_METADATA_FILE).write_text(json.dumps({**metadata, key: value}))
        with pytest.raises(ValueError, match=message):
            load_rllib_policy(bad, env)
    bad = tmp_path / "no_modules"
    bad.mkdir()
    (bad / RLLIB_METADATA_FILE).write_text(json.dumps(metadata))
    with pytest.raises(ValueError, match="no RLModule 'shared'"):
        load_rllib_policy(bad, env, trust_pickle=True)


def test_an_existing_directory_that_is_not_a_checkpoint_is_kept(tmp_path):
    (tmp_path / "notes.txt").write_text("mine")
    with pytest.raises(FileExistsError, match="not an RLlib checkpoint written here"):
        train_rllib_ppo(SCENARIO, EnvConfig(), TINY, tmp_path)
    assert (tmp_path / "notes.txt").read_text() == "mine"


@pytest.mark.parametrize(
    ("fields", "message"),
    [
        ({"iterations": 0}, "RLlibPPOConfig.iterations must be at least 1, got 0"),
        ({"minibatch_size": 0}, "RLlibPPOConfig.minibatch_size must be at least 1, got 0"),
        ({"num_env_runners": -1}, "RLlibPPOConfig.num_env_runners must be at least 0"),
        ({"torch_threads": 0}, "RLlibPPOConfig.torch_threads must be at least 1, got 0"),
        ({"policies": "both"}, "RLlibPPOConfig.policies must be one of"),
        ({"train_batch_size": 10, "minibatch_size": 20}, "minibatch_size \\(20\\) must not"),
        ({"hidden_sizes": ()}, "RLlibPPOConfig.hidden_sizes must be one or more"),
        ({"activation": "gelu"}, "RLlibPPOConfig.activation must be"),
        ({"lr": 0.0}, "RLlibPPOConfig.lr must be positive"),
        ({"gamma": 1.5}, "RLlibPPOConfig.gamma must lie in"),
        ({"gae_lambda": -0.1}, "RLlibPPOConfig.gae_lambda must lie in"),
    ],
)
def test_bad_settings_are_refused(fields, message):
    with pytest.raises(ValueError, match=message):
        RLlibPPOConfig(**fields)


def test_out_must_be_a_directory(tmp_path):
    (tmp_path / "file").write_text("")
    with pytest.raises(ValueError, match="RLlibPPOArgs.out must be a directory"):
        RLlibPPOArgs(out=tmp_path / "file")


def test_without_ray_the_modules_import_and_training_names_the_extra():
    # sys.modules["ray"] = None makes every `import ray...` raise ImportError, as without Ray.
    code = (
        "import sys; sys.modules['ray'] = None\n"
        "import train.rllib_ppo, baselines.rllib, train.__main__\n"
        "from baselines.rllib import RLlibPPOConfig, train_rllib_ppo\n"
        "from envs import EnvConfig, get_scenario\n"
        "try:\n"
        "    train_rllib_ppo(get_scenario('paper_wall'), EnvConfig(), RLlibPPOConfig(), 'x')\n"
        "except ImportError as error:\n"
        "    print(error)\n"
    )
    env = {**os.environ, "PYTHONPATH": str(REPO)}
    done = subprocess.run(
        [sys.executable, "-c", code], capture_output=True, text=True, env=env, cwd=REPO, check=True
    )
    assert "pip install -e '.[ray]'" in done.stdout


def test_a_checkpoint_is_refused_without_trust_pickle(shared):
    out, _ = shared
    env = target_tracking_v3.parallel_env(scenario=SCENARIO)
    with pytest.raises(ValueError, match="trust-pickle"):
        load_rllib_policy(out, env)
    with pytest.raises(ValueError, match="trust-pickle"):
        make_controllers(str(out), env)
