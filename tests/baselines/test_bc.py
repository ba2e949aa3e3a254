"""Behaviour cloning: the loss goes down, episodes are split whole, runs are reproducible."""

from __future__ import annotations

import numpy as np
import pytest
import torch

from baselines import BCConfig, PolicyArchitecture, split_episodes, train_bc


def test_training_drives_the_nll_and_the_action_error_down(tiny_demos):
    result = train_bc(tiny_demos, BCConfig(epochs=30, batch_size=64, patience=30))
    first, last = result.history[0], result.history[-1]
    assert last.train_nll < first.train_nll - 0.5
    assert last.validation_action_mse < 0.6 * first.validation_action_mse
    assert result.best_epoch == int(np.argmin([h.validation_nll for h in result.history]))
    assert result.train_episodes + result.validation_episodes == tiny_demos.n_episodes


def test_early_stopping_keeps_the_best_epoch(tiny_demos):
    config = BCConfig(epochs=300, batch_size=64, patience=5, learning_rate=1e-2)
    result = train_bc(tiny_demos, config)
    assert result.stopped_early
    assert len(result.history) == result.best_epoch + config.patience + 1
    observations = torch.as_tensor(tiny_demos.observations)
    actions = torch.as_tensor(tiny_demos.actions)
    validation = split_episodes(tiny_demos.episode, config.validation_fraction, config.seed)
    with torch.no_grad():
        _, log_prob, _ = result.policy.policy.evaluate_actions(
            observations[validation], actions[validation]
        )
    assert -float(log_prob.mean()) == pytest.approx(result.best.validation_nll, rel=1e-5)


def test_same_seed_gives_the_same_weights(tiny_demos):
    config = BCConfig(epochs=3, batch_size=32, architecture=PolicyArchitecture(hidden_sizes=(16,)))
    first = train_bc(tiny_demos, config).policy.policy.state_dict()
    second = train_bc(tiny_demos, config).policy.policy.state_dict()
    assert first.keys() == second.keys()
    assert all(torch.equal(first[name], second[name]) for name in first)
    other = train_bc(
        tiny_demos, BCConfig(epochs=3, batch_size=32, seed=1, architecture=config.architecture)
    )
    assert not torch.equal(
        first["action_net.weight"], other.policy.policy.state_dict()["action_net.weight"]
    )


def test_validation_split_is_by_whole_episode_and_stable_as_data_grow():
    episode = np.repeat(np.arange(10), 5)
    held_out = split_episodes(episode, 0.3, seed=0)
    for e in range(10):
        assert len(set(held_out[episode == e])) == 1
    assert 0 < held_out.sum() < len(episode)
    grown = np.repeat(np.arange(30), 5)
    assert np.array_equal(split_episodes(grown, 0.3, seed=0)[: len(episode)], held_out)
    assert split_episodes(np.array([0, 0, 1]), 0.01, seed=0).any()
    assert not split_episodes(np.array([0, 0, 1]), 0.99, seed=0).all()
    with pytest.raises(ValueError, match="at least 2 episodes"):
        split_episodes(np.zeros(4, dtype=np.int64), 0.2, seed=0)


def test_observation_statistics_come_from_the_training_rows(tiny_demos):
    result = train_bc(tiny_demos, BCConfig(epochs=1))
    scaler = result.policy.policy.features_extractor
    validation = split_episodes(tiny_demos.episode, 0.2, 0)
    train_rows = tiny_demos.observations[~validation].astype(np.float64)
    np.testing.assert_allclose(scaler.offset.numpy(), train_rows.mean(axis=0), atol=1e-5)
    # Padding never varies: its scale stays 1, so it stays at zero after scaling.
    padded = tiny_demos.layout.slices["mate_mask"].start + 1
    assert float(scaler.scale[padded]) == 1.0


def test_tensorboard_scalars_are_written(tiny_demos, tmp_path):
    train_bc(tiny_demos, BCConfig(epochs=2), tensorboard_dir=tmp_path / "tb")
    assert list((tmp_path / "tb").glob("events.out.tfevents.*"))


def test_tensorboard_logs_without_tensorboard_are_refused(tiny_demos, tmp_path, monkeypatch):
    import importlib.util

    real_find_spec = importlib.util.find_spec
    monkeypatch.setattr(
        importlib.util,
        "find_spec",
        lambda name, *a: None if name == "tensorboard" else real_find_spec(name, *a),
    )
    with pytest.raises(ValueError, match="pip install tensorboard"):
        train_bc(tiny_demos, BCConfig(epochs=1), tensorboard_dir=tmp_path / "tb")
    assert not (tmp_path / "tb").exists()
    # The command lines refuse before any work, naming the option.
    from train.bc import BCArgs
    from train.dagger import DAggerArgs
    from train.ppo import PPOArgs

    for args in (BCArgs, DAggerArgs, PPOArgs):
        kwargs = {"demos": tmp_path / "d.npz"} if args is BCArgs else {}
        with pytest.raises(ValueError, match=f"{args.__name__}.tensorboard"):
            args(tensorboard=tmp_path / "tb", **kwargs)


@pytest.mark.parametrize(
    ("field", "value"),
    [("epochs", 0), ("batch_size", -1), ("learning_rate", 0.0), ("validation_fraction", 1.0)],
)
def test_bad_settings_name_the_field(field, value):
    with pytest.raises(ValueError, match=f"BCConfig.{field}"):
        BCConfig(**{field: value})
    with pytest.raises(ValueError, match="PolicyArchitecture.hidden_sizes"):
        PolicyArchitecture(hidden_sizes=())


def test_checkpoint_metadata_records_the_training_seeds(tiny_demos):
    from train.benchmark import recorded_training_seeds

    result = train_bc(tiny_demos, BCConfig(epochs=1, batch_size=64))
    seeds = sorted(set(tiny_demos.seed.tolist()))
    assert result.policy.metadata["training_seeds"] == seeds
    assert recorded_training_seeds(result.policy.metadata) == set(seeds)
