"""The policy registry: every policy class is reachable, and every entry builds or loads."""

from __future__ import annotations

import importlib
import inspect
import pkgutil

import numpy as np
import pytest

import baselines
import controllers
from baselines import LearnedPolicy, PolicyArchitecture, build_policy
from baselines.registry import (
    NAMED_POLICIES,
    POLICY_FILES,
    check_policy,
    make_controllers,
    policy_factory,
    policy_file_kind,
    policy_names,
)
from controllers import Controller, Policy
from envs import target_tracking_v3
from envs.gym_env import TargetTrackingGymEnv, teammate_policy_names


def _policy_classes() -> set[type]:
    """Every concrete Policy subclass defined in controllers and baselines."""
    found: set[type] = set()
    for package in (controllers, baselines):
        for module_info in pkgutil.walk_packages(package.__path__, f"{package.__name__}."):
            try:
                module = importlib.import_module(module_info.name)
            except ModuleNotFoundError as error:
                # Modules of an optional extra (BenchMARL) that is not installed define no
                # policy of the project's contract.
                if error.name is None or error.name.split(".")[0] in {"controllers", "baselines"}:
                    raise
                continue
            for _, cls in inspect.getmembers(module, inspect.isclass):
                if (
                    issubclass(cls, Policy)
                    and cls.__module__ == module.__name__
                    and not inspect.isabstract(cls)
                ):
                    found.add(cls)
    return found


def test_every_policy_class_is_registered():
    registered = {cls for entry in NAMED_POLICIES.values() for cls in entry.produces} | {
        cls for entry in POLICY_FILES.values() for cls in entry.produces
    }
    classes = _policy_classes()
    assert classes, "no Policy subclass found: the walk is broken"
    missing = sorted(cls.__qualname__ for cls in classes - registered)
    assert not missing, f"policy classes reachable from no registry entry: {missing}"


def test_the_packaged_entry_points_are_registry_names():
    # The Gymnasium view resolves names through the entry-point group: it must offer the
    # registry's policies, and the registry every name the group holds.
    assert {"nmpfc", "apf"} <= set(teammate_policy_names())
    assert set(teammate_policy_names()) <= set(policy_names())


@pytest.mark.parametrize("name", sorted(NAMED_POLICIES))
def test_every_name_builds_one_controller_per_agent(name):
    env = target_tracking_v3.parallel_env(scenario="open_field")
    built = make_controllers(name, env)
    assert list(built) == env.possible_agents
    assert len({id(c) for c in built.values()}) == len(built), "agents must not share memory"
    observations, _ = env.reset(seed=0)
    for agent, controller in built.items():
        assert isinstance(controller, NAMED_POLICIES[name].produces)
        assert isinstance(controller, Controller)
        action, _ = controller.predict(observations[agent])
        assert action.shape == (3,) and np.all(np.abs(action) <= 1.0)


def test_a_pt_file_loads_shared_and_as_a_gymnasium_teammate(tmp_path):
    env = target_tracking_v3.parallel_env(scenario="paper_wall")
    architecture = PolicyArchitecture()
    policy = LearnedPolicy(build_policy(env.layout, architecture), env.layout, architecture)
    path = tmp_path / "student.pt"
    policy.save(path, kind="behaviour_cloning")
    assert policy_file_kind(path) == ".pt"
    built = make_controllers(str(path), env)
    assert list(built) == env.possible_agents and len({id(c) for c in built.values()}) == 1
    gym_env = TargetTrackingGymEnv(scenario="paper_wall", teammate_policy=policy_factory(str(path)))
    gym_env.reset(seed=0)
    gym_env.step(np.zeros(3, dtype=np.float32))


def test_pickled_kinds_are_refused_before_anything_is_read(tmp_path):
    zipped = tmp_path / "model.zip"
    zipped.write_bytes(b"not read")
    directory = tmp_path / "rllib_run"
    directory.mkdir()
    assert POLICY_FILES[".zip"].pickled and POLICY_FILES["rllib"].pickled
    assert not POLICY_FILES[".pt"].pickled
    with pytest.raises(ValueError, match="an SB3 .zip is a pickle"):
        check_policy(str(zipped))
    with pytest.raises(ValueError, match="an RLlib checkpoint is a pickle"):
        policy_factory(str(directory))
    with pytest.raises(ValueError, match="unknown policy 'nmpc'"):
        check_policy("nmpc")
    with pytest.raises(FileNotFoundError, match="no policy file at runs/x.pt"):
        check_policy("runs/x.pt")
    odd = tmp_path / "model.onnx"
    odd.write_bytes(b"")
    with pytest.raises(ValueError, match="unknown policy file type '.onnx'"):
        check_policy(str(odd))
