"""Expert data: what roll_out records, the on-disk format, and the errors for bad files."""

from __future__ import annotations

import json
import zipfile

import numpy as np
import pytest

from baselines import (
    FORMAT_VERSION,
    Demonstrations,
    load_demonstrations,
    roll_out,
    save_demonstrations,
)
from baselines.dataset import _ROW_FIELDS
from controllers import NMPFC
from envs import (
    COST_INFO_KEYS,
    TERM_KEYS,
    EnvConfig,
    ObservationLayout,
    get_scenario,
    target_tracking_v3,
)


def _arrays(demos: Demonstrations) -> dict[str, np.ndarray]:
    return {name: getattr(demos, name) for name in _ROW_FIELDS}


def _assert_same(first: Demonstrations, second: Demonstrations) -> None:
    for name, values in _arrays(first).items():
        np.testing.assert_array_equal(values, getattr(second, name), err_msg=name)


def test_rows_replay_the_expert_episode_exactly(tiny_demos, tiny_scenario):
    """Stepping a fresh env with the stored actions gives the stored observations and costs."""
    env = target_tracking_v3.parallel_env(scenario=tiny_scenario)
    episode = tiny_demos.subset(tiny_demos.episode == 2)
    observations, _ = env.reset(seed=int(episode.seed[0]))
    for step in range(env.max_steps):
        rows = np.flatnonzero(episode.step == step)
        assert episode.agent[rows].tolist() == [0, 1]
        actions = {}
        for row in rows:
            agent = env.possible_agents[episode.agent[row]]
            np.testing.assert_array_equal(observations[agent], episode.observations[row])
            actions[agent] = episode.actions[row]
        observations, _, _, _, infos = env.step(actions)
        for row in rows:
            info = infos[env.possible_agents[episode.agent[row]]]
            terms = [info[k] for k in COST_INFO_KEYS]
            np.testing.assert_array_equal(terms, episode.cost_terms[row])
    assert np.all(episode.expert_executed) and np.all(episode.iteration == 0)
    assert set(episode.scenario.tolist()) == {"paper_wall"}


def test_labels_are_the_nmpfc_run_on_each_robot_s_observations(tiny_demos, tiny_scenario):
    env = target_tracking_v3.parallel_env(scenario=tiny_scenario)
    for episode in range(2):
        for agent in range(2):
            rows = np.flatnonzero((tiny_demos.episode == episode) & (tiny_demos.agent == agent))
            expert = NMPFC.from_env(env)
            replayed = [expert.predict(obs)[0] for obs in tiny_demos.observations[rows]]
            np.testing.assert_array_equal(np.stack(replayed), tiny_demos.actions[rows])


def test_labels_search_where_no_robot_has_a_track():
    # lost_ball: nobody sees the ball at first, so the expert searches; the labels must be what
    # the running expert commands there, not the stop.
    scenario = get_scenario("lost_ball", time_limit_s=2.0)
    demos = roll_out(scenario, EnvConfig(), [0, 1], num_envs=2)
    env = target_tracking_v3.parallel_env(scenario=scenario)
    known = env.layout.slices["target_known"]
    unknown = demos.observations[:, known][:, 0] == 0
    assert unknown.sum() > 10
    # Without the search these rows would all be the stop.
    rows = np.flatnonzero(unknown)
    stop = NMPFC.from_env(env, search=None).predict(demos.observations[rows])[0]
    assert np.all(stop == stop[0])
    assert np.abs(demos.actions[rows] - stop).max() > 0.1
    for episode in range(2):
        for agent in range(env.n_robots):
            rows = np.flatnonzero((demos.episode == episode) & (demos.agent == agent))
            expert = NMPFC.from_env(env)
            replayed = [expert.predict(obs)[0] for obs in demos.observations[rows]]
            np.testing.assert_array_equal(np.stack(replayed), demos.actions[rows])


def test_collection_is_deterministic_and_independent_of_lockstep_width(tiny_demos, tiny_scenario):
    again = roll_out(tiny_scenario, EnvConfig(), [0, 1, 2, 3], num_envs=3)
    _assert_same(tiny_demos, again)
    assert len(tiny_demos) == 4 * 20 * 2


def test_batched_worlds_give_the_rows_of_single_envs(tiny_demos, tiny_scenario):
    singles = roll_out(tiny_scenario, EnvConfig(), [0, 1, 2, 3], num_envs=4, batched_worlds=False)
    _assert_same(tiny_demos, singles)


def test_save_load_round_trip(tiny_demos, tmp_path):
    path = tmp_path / "demos.npz"
    save_demonstrations(tiny_demos, path)
    loaded = load_demonstrations(path, ObservationLayout(8, 8))
    _assert_same(tiny_demos, loaded)
    with np.load(path) as archive:
        assert int(archive["format_version"]) == FORMAT_VERSION
        assert tuple(archive["term_keys"]) == TERM_KEYS
    assert [p.name for p in tmp_path.iterdir()] == ["demos.npz"]


def test_concatenate_keeps_episode_ids_unique(tiny_demos):
    both = tiny_demos.concatenate(tiny_demos)
    assert len(both) == 2 * len(tiny_demos)
    assert both.n_episodes == 2 * tiny_demos.n_episodes


def _rewrite(path, source, **changes):
    with np.load(source) as archive:
        content = {name: archive[name] for name in archive.files}
    content.update(changes)
    for name in [name for name, value in changes.items() if value is None]:
        del content[name]
    np.savez(path, **content)


@pytest.fixture
def saved(tiny_demos, tmp_path):
    path = tmp_path / "good.npz"
    save_demonstrations(tiny_demos, path)
    return path


def test_another_format_version_is_refused(saved, tmp_path):
    path = tmp_path / "v2.npz"
    _rewrite(path, saved, format_version=np.int64(FORMAT_VERSION + 1))
    with pytest.raises(ValueError, match="format version 2; this library reads version 1"):
        load_demonstrations(path)


def test_truncated_and_corrupt_files_are_refused(saved, tmp_path):
    raw = saved.read_bytes()
    truncated = tmp_path / "truncated.npz"
    truncated.write_bytes(raw[: len(raw) // 2])
    with pytest.raises(ValueError, match="truncated or corrupt"):
        load_demonstrations(truncated)
    flipped = bytearray(raw)
    flipped[len(raw) // 3] ^= 0xFF
    corrupt = tmp_path / "corrupt.npz"
    corrupt.write_bytes(bytes(flipped))
    with pytest.raises(ValueError, match="truncated or corrupt"):
        load_demonstrations(corrupt)
    with zipfile.ZipFile(tmp_path / "other.npz", "w") as archive:
        archive.writestr("readme.txt", "not a data set")
    with pytest.raises(ValueError, match="no format_version"):
        load_demonstrations(tmp_path / "other.npz")


def test_nan_missing_keys_and_bad_shapes_are_refused(saved, tiny_demos, tmp_path):
    observations = tiny_demos.observations.copy()
    observations[7, 3] = np.nan
    _rewrite(tmp_path / "nan.npz", saved, observations=observations)
    with pytest.raises(ValueError, match=r"observations hold NaN or inf \(first at row 7\)"):
        load_demonstrations(tmp_path / "nan.npz")
    _rewrite(tmp_path / "missing.npz", saved, cost_terms=None)
    with pytest.raises(ValueError, match=r"missing entries \['cost_terms'\]"):
        load_demonstrations(tmp_path / "missing.npz")
    _rewrite(tmp_path / "short.npz", saved, step=tiny_demos.step[:-1])
    with pytest.raises(ValueError, match="step must have shape"):
        load_demonstrations(tmp_path / "short.npz")
    with pytest.raises(FileNotFoundError):
        load_demonstrations(tmp_path / "nowhere.npz")


def test_observation_size_must_match_the_environment(saved):
    with pytest.raises(ValueError, match="observation size 140 .* does not match .* 108"):
        load_demonstrations(saved, ObservationLayout(max_team_size=4, max_obstacles=8))


def test_actions_outside_the_box_are_refused(tiny_demos):
    arrays = _arrays(tiny_demos)
    arrays["actions"] = arrays["actions"] * 2.0 + 0.5
    with pytest.raises(ValueError, match=r"actions must lie in \[-1, 1\]"):
        Demonstrations(max_team_size=8, max_obstacles=8, **arrays)


def test_the_layout_is_recorded_and_a_reordering_refused_by_name(saved, tmp_path):
    with np.load(saved) as archive:
        recorded = json.loads(str(archive["layout"]))
    assert recorded == ObservationLayout(8, 8).describe()
    fields = recorded["fields"]
    fields[4], fields[5] = fields[5], fields[4]
    _rewrite(tmp_path / "reordered.npz", saved, layout=np.array(json.dumps(recorded)))
    with pytest.raises(ValueError, match="field 4 was recorded as 'mate_position'"):
        load_demonstrations(tmp_path / "reordered.npz")
    # Files written before the layout was recorded are read as layout version 1.
    _rewrite(tmp_path / "old.npz", saved, layout=None)
    assert load_demonstrations(tmp_path / "old.npz", ObservationLayout(8, 8)).layout.size > 0
