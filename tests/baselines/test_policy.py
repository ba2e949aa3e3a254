"""LearnedPolicy: the Controller protocol, checkpoints, and the errors for bad checkpoints."""

from __future__ import annotations

import numpy as np
import pytest
import torch

from baselines import CHECKPOINT_VERSION, LearnedPolicy, load_policy
from baselines.policy.checkpoint import _state_digest
from controllers import Controller
from envs import EnvConfig, target_tracking_v3


def test_is_a_controller_with_batched_and_single_predict(tiny_policy, tiny_demos):
    assert isinstance(tiny_policy, Controller)
    observations = tiny_demos.observations[:5]
    actions, state = tiny_policy.predict(observations)
    assert state is None and actions.shape == (5, 3) and actions.dtype == np.float32
    single, _ = tiny_policy.predict(observations[2])
    np.testing.assert_array_equal(single, actions[2])  # row by row, the same sums
    with torch.no_grad():
        gaussian = tiny_policy.policy.get_distribution(torch.as_tensor(observations)).distribution
    # The compiled mean against torch's forward pass: float32 rounding only.
    np.testing.assert_allclose(actions, np.clip(gaussian.mean.numpy(), -1, 1), atol=1e-5)


@pytest.mark.parametrize("activation", ["tanh", "relu"])
def test_compiled_mean_follows_in_place_updates(activation, tiny_demos):
    from baselines import PolicyArchitecture
    from baselines.policy import build_policy
    from envs import ObservationLayout

    layout = ObservationLayout(8, 8)
    architecture = PolicyArchitecture(hidden_sizes=(16, 8), activation=activation)
    network = build_policy(layout, architecture)
    policy = LearnedPolicy(network, layout, architecture)
    observations = tiny_demos.observations[:6]
    before, _ = policy.predict(observations)
    with torch.no_grad():  # what an optimiser step or load_state_dict does: in place
        for parameter in network.parameters():
            parameter.mul_(1.5)
        network.features_extractor.offset.add_(0.1)
        reference = network.get_distribution(torch.as_tensor(observations)).distribution.mean
    after, _ = policy.predict(observations)
    assert not np.allclose(before, after)
    np.testing.assert_allclose(after, np.clip(reference.numpy(), -1, 1), atol=1e-5)


def test_stochastic_actions_are_seeded_by_reset(tiny_policy, tiny_demos):
    observations = tiny_demos.observations[:8]
    tiny_policy.reset(seed=3)
    first, _ = tiny_policy.predict(observations, deterministic=False)
    tiny_policy.reset(seed=3)
    second, _ = tiny_policy.predict(observations, deterministic=False)
    np.testing.assert_array_equal(first, second)
    assert np.all(np.abs(first) <= 1.0)
    assert not np.array_equal(first, tiny_policy.predict(observations)[0])


def test_bad_observations_are_refused(tiny_policy, tiny_demos):
    with pytest.raises(ValueError, match=r"expected an observation \(140,\)"):
        tiny_policy.predict(np.zeros(12))
    bad = tiny_demos.observations[:3].copy()
    bad[1, 0] = np.inf
    with pytest.raises(ValueError, match="observation row 1 holds NaN or inf"):
        tiny_policy.predict(bad)


def test_checkpoint_round_trip_gives_identical_actions(tiny_policy, tiny_demos, tmp_path):
    path = tmp_path / "bc.pt"
    tiny_policy.save(path, kind="behaviour_cloning")
    checkpoint = torch.load(path, weights_only=True)
    assert checkpoint["format_version"] == CHECKPOINT_VERSION
    sizes = {"max_team_size": 8, "max_obstacles": 8, "size": 140}
    assert {key: checkpoint["layout"][key] for key in sizes} == sizes
    assert checkpoint["net_arch"] == {"pi": [64, 64], "vf": [64, 64]}
    env = target_tracking_v3.parallel_env(scenario="paper_wall")
    loaded = load_policy(path, env)
    assert isinstance(loaded, LearnedPolicy)
    np.testing.assert_array_equal(
        loaded.predict(tiny_demos.observations)[0], tiny_policy.predict(tiny_demos.observations)[0]
    )
    assert loaded.metadata["kind"] == "behaviour_cloning"
    assert loaded.metadata["samples"] == len(tiny_demos)


@pytest.fixture
def checkpoint_path(tiny_policy, tmp_path):
    path = tmp_path / "good.pt"
    tiny_policy.save(path, kind="behaviour_cloning")
    return path


def _edited(checkpoint_path, tmp_path, edit):
    checkpoint = torch.load(checkpoint_path, weights_only=True)
    edit(checkpoint)
    path = tmp_path / "edited.pt"
    torch.save(checkpoint, path)
    return path


def test_corrupted_checkpoints_are_refused(checkpoint_path, tmp_path):
    raw = checkpoint_path.read_bytes()
    (tmp_path / "truncated.pt").write_bytes(raw[: len(raw) // 2])
    with pytest.raises(ValueError, match="not a readable policy checkpoint"):
        LearnedPolicy.load(tmp_path / "truncated.pt")
    (tmp_path / "garbage.pt").write_bytes(b"not a checkpoint at all")
    with pytest.raises(ValueError, match="not a readable policy checkpoint"):
        LearnedPolicy.load(tmp_path / "garbage.pt")

    def perturb(checkpoint):
        checkpoint["state_dict"]["action_net.weight"][0, 0] += 1.0

    with pytest.raises(ValueError, match="checksum: the file is corrupted"):
        LearnedPolicy.load(_edited(checkpoint_path, tmp_path, perturb))


def test_other_versions_layouts_and_architectures_are_refused(checkpoint_path, tmp_path):
    def new_version(checkpoint):
        checkpoint["format_version"] = CHECKPOINT_VERSION + 1

    with pytest.raises(ValueError, match="format version 2; this library reads version 1"):
        LearnedPolicy.load(_edited(checkpoint_path, tmp_path, new_version))

    small = target_tracking_v3.parallel_env(
        scenario="paper_wall", config=EnvConfig(max_team_size=4)
    )
    with pytest.raises(ValueError, match="trained for observation size 140 .* has 108"):
        load_policy(checkpoint_path, small)

    def other_net(checkpoint):
        checkpoint["net_arch"] = {"pi": [32], "vf": [32]}

    with pytest.raises(ValueError, match="do not fit net_arch"):
        LearnedPolicy.load(_edited(checkpoint_path, tmp_path, other_net))

    def no_layout(checkpoint):
        del checkpoint["layout"]

    with pytest.raises(ValueError, match=r"missing entries \['layout'\]"):
        LearnedPolicy.load(_edited(checkpoint_path, tmp_path, no_layout))


def test_checkpoints_record_the_layout_fields_and_refuse_a_reordering(checkpoint_path, tmp_path):
    checkpoint = torch.load(checkpoint_path, weights_only=True)
    env = target_tracking_v3.parallel_env(scenario="paper_wall")
    assert checkpoint["layout"] == env.layout.describe()

    def reordered(checkpoint):
        fields = checkpoint["layout"]["fields"]
        fields[0], fields[1] = fields[1], fields[0]

    with pytest.raises(ValueError, match="field 0 was recorded as 'self_heading'"):
        load_policy(_edited(checkpoint_path, tmp_path, reordered), env)

    def sizes_only(checkpoint):
        for key in ("version", "fields"):
            del checkpoint["layout"][key]

    # Written before the fields were recorded: read as layout version 1.
    old = LearnedPolicy.load(_edited(checkpoint_path, tmp_path, sizes_only), env.layout)
    assert old.layout == env.layout


def test_the_committed_students_load_those_without_fields_as_layout_version_1():
    from pathlib import Path

    learned = Path(__file__).resolve().parents[2] / "docs/results/learned"
    paths = sorted(learned.rglob("*.pt"))
    old = [p for p in paths if "fields" not in torch.load(p, weights_only=True)["layout"]]
    # The DAgger students of the first benchmark predate the recorded fields; the MAPPO
    # students of the 2026-12-25 run record them.
    assert learned / "dagger_paper_wall.pt" in old and learned / "mappo_paper_wall.pt" not in old
    for path in paths:
        assert LearnedPolicy.load(path).layout.size > 0, path


def test_unknown_files_are_refused(tmp_path):
    env = target_tracking_v3.parallel_env(scenario="paper_wall")
    (tmp_path / "policy.onnx").write_bytes(b"")
    with pytest.raises(ValueError, match="unknown policy file type '.onnx'"):
        load_policy(tmp_path / "policy.onnx", env)
    with pytest.raises(FileNotFoundError):
        load_policy(tmp_path / "missing.pt", env)


def test_nan_weights_with_a_correct_checksum_are_refused_naming_the_file(checkpoint_path, tmp_path):
    def poison(checkpoint):
        state = checkpoint["state_dict"]
        state["action_net.weight"][0, 0] = float("nan")
        checkpoint["state_dict_sha256"] = _state_digest(state)

    path = _edited(checkpoint_path, tmp_path, poison)
    with pytest.raises(ValueError, match=rf"{path}.*action_net.weight.*NaN or inf"):
        load_policy(path, target_tracking_v3.parallel_env(scenario="paper_wall"))


def test_an_empty_checkpoint_is_refused_as_unreadable(tmp_path):
    (tmp_path / "empty.pt").write_bytes(b"")
    with pytest.raises(ValueError, match="empty.pt: not a readable policy checkpoint"):
        LearnedPolicy.load(tmp_path / "empty.pt")


def test_a_failed_save_keeps_the_previous_checkpoint_and_leaves_no_partial_file(
    tiny_policy, checkpoint_path, file_size_limit_zero
):
    before = checkpoint_path.read_bytes()
    # torch reports the failed write as a RuntimeError of its zip writer.
    with file_size_limit_zero(), pytest.raises((OSError, RuntimeError)):
        tiny_policy.save(checkpoint_path, kind="behaviour_cloning")
    assert checkpoint_path.read_bytes() == before
    assert sorted(p.name for p in checkpoint_path.parent.iterdir()) == [checkpoint_path.name]
