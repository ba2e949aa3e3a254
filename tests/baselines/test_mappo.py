"""MAPPO / IPPO (baselines/mappo.py) at a tiny budget: settings, GAE, seeding, masks, students."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest
import torch
from torch.distributions.kl import kl_divergence

from baselines import LearnedPolicy
from baselines.mappo import BatchedTeams, MAPPOConfig, Teams, generalised_advantages, train_mappo
from baselines.policy import action_gaussian
from envs import EnvConfig, RewardConfig, get_scenario

TINY = dict(num_envs=2, n_steps=16, n_epochs=2, num_minibatches=2, total_robot_steps=2 * 2 * 16 * 2)


@pytest.mark.parametrize(
    "field, value",
    [
        ("num_envs", 0),
        ("n_steps", True),
        ("learning_rate", float("nan")),
        ("gamma", 1.5),
        ("ent_coef", -0.1),
        ("critic_input", "everything"),
        ("critic_hidden_sizes", ()),
        ("seed", -1),
        ("student_log_std", float("inf")),
        ("critic_warmup_iterations", -1),
        ("anchor_coef", -0.5),
        ("target_kl", 0.0),
        ("batched_env", 1),
    ],
)
def test_bad_settings_are_refused_by_name(field, value):
    with pytest.raises(ValueError, match=f"MAPPOConfig.{field}"):
        MAPPOConfig(**{field: value})


def test_gae_matches_the_discounted_sum_of_td_errors():
    rng = np.random.default_rng(0)
    steps, rows, gamma, lam = 12, 5, 0.9, 0.8
    rewards = torch.as_tensor(rng.normal(size=(steps, rows)))
    values = torch.as_tensor(rng.normal(size=(steps, rows)))
    ends = torch.as_tensor((rng.random((steps, rows)) < 0.2).astype(np.float64))
    next_value = torch.as_tensor(rng.normal(size=rows))
    advantages = generalised_advantages(rewards, values, ends, next_value, gamma, lam)
    for row in range(rows):
        for t in range(steps):
            expected, weight = 0.0, 1.0
            for k in range(t, steps):
                following = next_value[row] if k == steps - 1 else values[k + 1, row]
                live = 1.0 - float(ends[k, row])
                delta = float(rewards[k, row] + gamma * following * live - values[k, row])
                expected += weight * delta
                if not live:
                    break
                weight *= gamma * lam
            assert float(advantages[t, row]) == pytest.approx(expected, rel=1e-9, abs=1e-12)


def _weights(result) -> dict[str, torch.Tensor]:
    return {k: v.clone() for k, v in result.policy.policy.state_dict().items()}


def test_the_same_seed_trains_the_same_weights_and_another_seed_does_not():
    config = MAPPOConfig(critic_input="observation", **TINY)
    first = _weights(train_mappo("paper_wall", None, config))
    second = _weights(train_mappo("paper_wall", None, config))
    other = _weights(
        train_mappo("paper_wall", None, MAPPOConfig(critic_input="observation", seed=1, **TINY))
    )
    assert all(torch.equal(first[k], second[k]) for k in first)
    assert not all(torch.equal(first[k], other[k]) for k in first)


def test_training_changes_the_actor_and_logs_every_iteration():
    config = MAPPOConfig(critic_input="observation", **{**TINY, "total_robot_steps": 2 * 96})
    logged = []
    result = train_mappo("open_field", None, config, log=logged.append)
    assert [s.iteration for s in logged] == [0, 1]
    assert logged[-1].robot_steps == 2 * 16 * 2 * 3
    assert all(np.isfinite(s.value_loss) and np.isfinite(s.approx_kl) for s in logged)
    assert result.history == logged
    assert result.policy.metadata["kind"] == "ippo"


def test_a_robot_done_before_its_team_is_masked_until_the_team_resets():
    config = EnvConfig(reward=RewardConfig(terminate_on_contact=True))
    teams = Teams("team_of_n", 1, config, "observation")
    teams.reset(seed=0)
    # Only robot_0 drives (flat out, into the ball or a mate): it ends alone.
    actions = np.zeros((1, teams.n_robots, 3), np.float32)
    actions[0, 0, 0] = 1.0
    for _ in range(200):
        out = teams.step(actions)
        if out["terminated"][0, 0]:
            break
    else:
        pytest.fail("robot_0 had no contact in 200 flat-out steps")
    assert not out["terminated"][0, 1:].any() and teams.envs[0].agents
    after = teams.step(actions)
    assert after["acted"][0].tolist() == [False] + [True] * (teams.n_robots - 1)
    assert after["rewards"][0, 0] == 0.0


def test_the_trained_actor_is_a_student_checkpoint(tmp_path):
    config = MAPPOConfig(critic_input="observation", **TINY)
    result = train_mappo("paper_wall", None, config)
    path = tmp_path / "ippo.pt"
    result.policy.save(path, kind="ippo")
    loaded = LearnedPolicy.load(path, result.policy.layout)
    observation = np.zeros(result.policy.layout.size, np.float32)
    assert np.array_equal(loaded.predict(observation)[0], result.policy.predict(observation)[0])
    assert loaded.metadata["kind"] == "ippo"


def test_a_student_start_keeps_the_students_weights_before_training():
    config = MAPPOConfig(critic_input="observation", **TINY)
    student = train_mappo("paper_wall", None, config).policy
    evaluated = []
    train_mappo(
        "paper_wall",
        None,
        config,
        init_from=student,
        evaluate=lambda p: evaluated.append(p.predict(np.ones(p.layout.size, np.float32))[0]) or {},
    )
    before = student.predict(np.ones(student.layout.size, np.float32))[0]
    assert np.array_equal(evaluated[0], before)
    assert not np.array_equal(evaluated[-1], before)


def test_mappos_critic_reads_the_state_with_the_robots_index():
    teams = Teams("open_field", 2, None, "state")
    env = teams.envs[0]
    assert teams.critic_size == env.state_space.shape[0] + teams.n_robots
    _, critic_inputs = teams.reset(seed=0)
    state_size = env.state_space.shape[0]
    for e, world in enumerate(teams.envs):
        assert np.array_equal(critic_inputs[e, :, :state_size], np.stack([world.state()] * 3))
        assert np.array_equal(critic_inputs[e, :, state_size:], np.eye(3, dtype=np.float32))


def test_mappo_trains_on_the_state_and_differs_from_ippo():
    mappo = train_mappo("open_field", None, MAPPOConfig(critic_input="state", **TINY))
    ippo = train_mappo("open_field", None, MAPPOConfig(critic_input="observation", **TINY))
    assert mappo.policy.metadata["kind"] == "mappo"
    assert mappo.critic.net[0].in_features == Teams("open_field", 1, None, "state").critic_size
    first, other = _weights(mappo), _weights(ippo)
    assert not all(torch.equal(first[k], other[k]) for k in first)


@pytest.mark.parametrize("critic_input", ["state", "observation"])
def test_the_batched_env_trains_what_separate_envs_train(critic_input):
    # Episodes of 20 steps end inside the rollouts: autoreset and the timeout bootstrap count.
    scenario = dataclasses.replace(get_scenario("paper_wall"), time_limit_s=0.8)
    runs = [
        train_mappo(
            scenario,
            None,
            MAPPOConfig(critic_input=critic_input, batched_env=batched, **TINY),
        )
        for batched in (True, False)
    ]
    batched, single = (_weights(run) for run in runs)
    assert all(torch.equal(batched[k], single[k]) for k in batched)
    assert runs[0].history[-1].episodes > 0
    for a, b in zip(runs[0].history, runs[1].history, strict=True):
        assert (a.episodes, a.mean_episode_return, a.mean_episode_contacts, a.value_loss) == (
            b.episodes,
            b.mean_episode_return,
            b.mean_episode_contacts,
            b.value_loss,
        )


def test_batched_teams_read_each_worlds_state_with_the_robots_index():
    teams = BatchedTeams("open_field", 2, None, "state")
    _, critic_inputs = teams.reset(seed=0)
    states = teams.batched.state()
    state_size = states.shape[1]
    assert critic_inputs.shape == (2, 3, state_size + 3)
    for e in range(2):
        assert np.array_equal(critic_inputs[e, :, :state_size], np.stack([states[e]] * 3))
        assert np.array_equal(critic_inputs[e, :, state_size:], np.eye(3, dtype=np.float32))


def _student():
    return train_mappo("paper_wall", None, MAPPOConfig(critic_input="observation", **TINY)).policy


def test_critic_warmup_leaves_the_actor_as_it_started():
    student = _student()
    config = MAPPOConfig(critic_warmup_iterations=2, student_log_std=-1.5, **TINY)
    result = train_mappo("paper_wall", None, config, init_from=student)
    trained = result.policy.policy.state_dict()
    for key, value in student.policy.state_dict().items():
        if key == "log_std":
            assert torch.equal(trained[key], torch.full_like(value, -1.5))
        else:
            assert torch.equal(trained[key], value), key
    assert np.isfinite(result.history[-1].value_loss)


def test_the_anchor_keeps_a_student_start_near_the_student():
    student = _student()
    observations = torch.as_tensor(
        np.random.default_rng(0).normal(size=(256, student.layout.size)), dtype=torch.float32
    )

    def drift(anchor_coef: float) -> float:
        config = MAPPOConfig(anchor_coef=anchor_coef, learning_rate=3e-3, **TINY)
        trained = train_mappo("paper_wall", None, config, init_from=student).policy
        with torch.no_grad():
            start = action_gaussian(student.policy, observations)
            now = action_gaussian(trained.policy, observations)
            return float(kl_divergence(start, now).sum(-1).mean())

    free, anchored = drift(0.0), drift(50.0)
    assert 0.0 < anchored < 0.5 * free


def test_target_kl_stops_the_update_early():
    full = train_mappo("paper_wall", None, MAPPOConfig(**TINY)).history
    stopped = train_mappo("paper_wall", None, MAPPOConfig(target_kl=1e-6, **TINY)).history
    planned = TINY["n_epochs"] * TINY["num_minibatches"]
    assert [s.updates for s in full] == [planned] * len(full)
    assert all(1 <= s.updates < planned for s in stopped)
