"""The info keys and contact kinds live in a light module: reading logs needs no pymunk."""

from __future__ import annotations

import subprocess
import sys

import envs
from envs.info_keys import CONTACT_INFO_KEYS, CONTACT_KINDS, INFO_KEYS


def _imports_pymunk(statement: str) -> bool:
    probe = f"import sys\n{statement}\nprint('pymunk' in sys.modules)"
    result = subprocess.run(
        [sys.executable, "-c", probe], capture_output=True, text=True, check=True
    )
    return result.stdout.strip() == "True"


def test_importing_train_metrics_does_not_import_pymunk():
    assert not _imports_pymunk("import train.metrics")


def test_importing_envs_does_not_import_pymunk_until_an_env_is_asked_for():
    assert not _imports_pymunk("import envs; envs.EnvConfig(); envs.get_scenario('paper_wall')")
    assert _imports_pymunk("import envs; envs.TargetTrackingEnv")


def test_the_env_reports_contacts_in_the_kinds_order():
    env = envs.target_tracking_v3.parallel_env("paper_wall")
    _, infos = env.reset(seed=0)
    assert tuple(k for k in infos["robot_0"] if k.startswith("contacts_")) == CONTACT_INFO_KEYS
    assert CONTACT_INFO_KEYS == tuple(f"contacts_{kind}" for kind in CONTACT_KINDS)
    assert tuple(infos["robot_0"]) == INFO_KEYS
