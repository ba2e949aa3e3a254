"""``export-minari``: NMPFC episodes of one robot's view as a Minari dataset, and back.

Runs where the ``marl`` extra is installed (``make test-marl``); skipped elsewhere.
"""

from __future__ import annotations

import numpy as np
import pytest

minari = pytest.importorskip(
    "minari", reason="Minari is not installed: the marl extra (make setup-marl) runs this"
)

from envs import INFO_KEYS  # noqa: E402
from train.export_minari import ExportMinariArgs, export_minari  # noqa: E402


def test_export_then_load_and_recover_the_environment(tmp_path):
    args = ExportMinariArgs(
        scenario="paper_wall",
        learner="robot_1",
        episodes=2,
        seed=3,
        time_limit_s=0.8,
        root=tmp_path,
    )
    result = export_minari(args)
    assert result["episodes"] == 2 and result["steps"] == result["recorded_steps"] == 40
    dataset = minari.load_dataset(result["dataset_id"])
    episode = next(dataset.iterate_episodes())
    assert episode.observations.shape == (21, 140)
    assert episode.actions.shape == (20, 3) and np.all(np.abs(episode.actions) <= 1)
    assert set(episode.infos) == set(INFO_KEYS)
    assert episode.infos["time_s"][-1] == pytest.approx(0.8)
    # The spec holds the scenario as a dict: recovering rebuilds the same environment.
    env = dataset.recover_environment()
    observation, _ = env.reset(seed=3)
    np.testing.assert_array_equal(observation, episode.observations[0])
    assert env.unwrapped.team.scenario == args.build_scenario()


def test_a_non_default_env_config_is_refused():
    from envs import EnvConfig

    with pytest.raises(ValueError, match="ExportMinariArgs.env"):
        ExportMinariArgs(env=EnvConfig(max_team_size=4))
