"""DAgger: mixture rollouts add expert-labelled student states; the beta schedule; the log."""

from __future__ import annotations

import numpy as np
import pytest
import torch

from baselines import (
    BCConfig,
    DAggerConfig,
    load_demonstrations,
    roll_out,
    run_dagger,
    train_bc,
)
from controllers import NMPFC, ZeroPolicy
from envs import EnvConfig, target_tracking_v3


def test_an_iteration_adds_student_states_labelled_by_the_nmpfc(tiny_demos, tiny_scenario):
    measured = []

    def evaluate(policy):
        measured.append(policy)
        return {"success_rate": 0.25}

    config = DAggerConfig(
        iterations=1, episodes_per_iteration=2, beta0=0.5, beta_decay=1.0, bc=BCConfig(epochs=2)
    )
    result = run_dagger(
        tiny_scenario, EnvConfig(), config, demonstrations=tiny_demos, evaluate=evaluate
    )
    data = result.demonstrations
    added = data.subset(data.iteration == 1)
    assert len(data) == len(tiny_demos) + len(added) and len(added) == 2 * 20 * 2
    assert added.n_episodes == 2 and set(added.episode).isdisjoint(tiny_demos.episode)
    # About half the executed actions were the student's (beta = 0.5).
    assert 0.3 < np.mean(~added.expert_executed) < 0.7
    env = target_tracking_v3.parallel_env(scenario=tiny_scenario)
    for episode in np.unique(added.episode):
        for agent in range(2):
            rows = np.flatnonzero((added.episode == episode) & (added.agent == agent))
            expert = NMPFC.from_env(env)
            labels = np.stack([expert.predict(obs)[0] for obs in added.observations[rows]])
            np.testing.assert_array_equal(labels, added.actions[rows])
    assert [row["iteration"] for row in result.log] == [0, 1]
    assert [row["beta"] for row in result.log] == [1.0, 0.5]
    assert result.log[1]["samples"] == len(data) and result.log[1]["success_rate"] == 0.25
    assert measured[-1] is result.policy and len(measured) == 2
    assert result.policy.metadata["dagger_iterations"] == 1


def test_beta_zero_executes_only_the_student(tiny_scenario):
    data = roll_out(tiny_scenario, EnvConfig(), [5], student=ZeroPolicy(), beta=0.0)
    last_action = data.layout.unpack(data.observations)["last_action"]
    # The stop command was executed throughout, while the expert asked for motion.
    assert np.all(last_action == 0.0) and not np.any(data.expert_executed)
    assert np.abs(data.actions).max() > 0.5


def test_mixture_rows_of_an_episode_depend_only_on_its_seed(tiny_scenario, tiny_policy):
    """Episodes can be split over batches, processes or machines: each has its own stream."""

    def mixed(seeds, num_envs):
        return roll_out(
            tiny_scenario,
            EnvConfig(),
            seeds,
            student=tiny_policy,
            beta=0.5,
            mixing_seed=11,
            num_envs=num_envs,
        )

    whole = mixed([3, 4, 5], num_envs=3)
    assert 0 < np.mean(whole.expert_executed) < 1
    for num_envs in (1, 2):
        again = mixed([3, 4, 5], num_envs=num_envs)
        for name in ("observations", "actions", "expert_executed", "cost_terms", "seed"):
            np.testing.assert_array_equal(getattr(again, name), getattr(whole, name))
    alone = mixed([4], num_envs=1)
    rows = whole.seed == 4
    for name in ("observations", "actions", "expert_executed", "cost_terms"):
        np.testing.assert_array_equal(getattr(alone, name), getattr(whole, name)[rows])
    # Another mixing seed draws differently.
    other = roll_out(tiny_scenario, EnvConfig(), [4], student=tiny_policy, beta=0.5, mixing_seed=12)
    assert not np.array_equal(other.expert_executed, alone.expert_executed)


def test_beta_schedule_and_settings():
    config = DAggerConfig(beta0=0.8, beta_decay=0.5)
    assert [config.beta(i) for i in range(3)] == [1.0, 0.4, 0.2]
    with pytest.raises(ValueError, match="DAggerConfig.beta_decay"):
        DAggerConfig(beta_decay=1.5)
    with pytest.raises(ValueError, match="DAggerConfig.episodes_per_iteration"):
        DAggerConfig(episodes_per_iteration=0)
    with pytest.raises(ValueError, match="a student is required"):
        roll_out(target_tracking_v3.parallel_env().scenario, EnvConfig(), [0], beta=0.5)


@pytest.mark.parametrize("warm_start", [True, False])
def test_each_iteration_trains_from_the_previous_student_or_afresh(
    warm_start, tiny_demos, tiny_scenario
):
    bc = BCConfig(epochs=2)
    config = DAggerConfig(iterations=1, episodes_per_iteration=1, bc=bc, warm_start=warm_start)
    result = run_dagger(tiny_scenario, EnvConfig(), config, demonstrations=tiny_demos)
    first, last = result.students
    init = first if warm_start else None
    expected = train_bc(result.demonstrations, bc, init_from=init).policy.policy.state_dict()
    got = last.policy.state_dict()
    assert all(torch.equal(got[name], expected[name]) for name in expected)


def test_a_stopped_run_goes_on_from_its_last_finished_iteration(
    tiny_demos, tiny_scenario, tmp_path
):
    config = DAggerConfig(iterations=2, episodes_per_iteration=1, bc=BCConfig(epochs=2))
    whole = run_dagger(tiny_scenario, EnvConfig(), config, demonstrations=tiny_demos)

    calls = []

    def stopping(*args, **kwargs):
        calls.append(kwargs.get("iteration"))
        if kwargs.get("iteration") == 2:
            raise KeyboardInterrupt  # stopped while rolling out iteration 2
        return roll_out(*args, **kwargs)

    directory = tmp_path / "dagger_iterations"
    with pytest.raises(KeyboardInterrupt):
        run_dagger(
            tiny_scenario,
            EnvConfig(),
            config,
            demonstrations=tiny_demos,
            rollouts=stopping,
            checkpoint_dir=directory,
        )
    assert sorted(p.name for p in directory.iterdir()) == [
        "data_0.npz",
        "data_1.npz",
        "iteration_0.pt",
        "iteration_1.pt",
        "log.json",
    ]
    # Each iteration keeps only the rows it added, not the aggregate so far.
    kept = [load_demonstrations(directory / f"data_{k}.npz") for k in range(2)]
    assert len(kept[0]) == len(tiny_demos)
    assert len(kept[1]) == whole.log[1]["new_samples"] > 0
    calls.clear()
    resumed = run_dagger(
        tiny_scenario,
        EnvConfig(),
        config,
        demonstrations=tiny_demos,
        rollouts=lambda *a, **k: calls.append(k.get("iteration")) or roll_out(*a, **k),
        checkpoint_dir=directory,
    )
    assert calls == [2]  # iterations 0 and 1 were not run again
    assert resumed.log == whole.log
    assert len(resumed.demonstrations) == len(whole.demonstrations)
    np.testing.assert_array_equal(resumed.demonstrations.actions, whole.demonstrations.actions)
    for got, expected in zip(resumed.students, whole.students, strict=True):
        a, b = got.policy.state_dict(), expected.policy.state_dict()
        assert all(torch.equal(a[name], b[name]) for name in b)
    other = DAggerConfig(iterations=3, episodes_per_iteration=1, bc=BCConfig(epochs=2))
    with pytest.raises(ValueError, match="other settings"):
        run_dagger(
            tiny_scenario, EnvConfig(), other, demonstrations=tiny_demos, checkpoint_dir=directory
        )
    (directory / "data_0.npz").rename(directory / "data.npz")
    with pytest.raises(ValueError, match="one data.npz"):
        run_dagger(
            tiny_scenario, EnvConfig(), config, demonstrations=tiny_demos, checkpoint_dir=directory
        )
