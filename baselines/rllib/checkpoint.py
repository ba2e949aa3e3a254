"""RLlib checkpoint directories: this project's metadata file, its checks, and loading the
modules as controllers (the layout of the directory: :mod:`baselines.rllib`)."""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any, Protocol

from baselines.policy import PICKLE_REFUSAL, check_trained_layout
from baselines.rllib.policy import RLlibPolicy, _require_rllib
from controllers.protocol import Controller
from envs import ObservationLayout

RLLIB_METADATA_FILE = "nmpfc_tracking_rllib.json"
"""This project's metadata file inside an RLlib checkpoint directory."""

RLLIB_FORMAT_VERSION = 1
"""Version of the metadata format this module writes and reads."""

SHARED_MODULE_ID = "shared"
"""Module id of the one RLModule of ``policies="shared"``."""

POLICY_MODES = ("shared", "per_robot")


class AgentsEnvLike(Protocol):
    """What :func:`load_rllib_policy` reads from the environment."""

    layout: ObservationLayout
    possible_agents: list[str]


def read_rllib_metadata(path: Path | str) -> dict[str, Any]:
    """This project's metadata of the RLlib checkpoint directory ``path`` (needs no Ray).

    Raises:
        FileNotFoundError: no such directory.
        ValueError: not a checkpoint written by :func:`train_rllib_ppo` (no or unreadable
            metadata, another format version, a missing or malformed entry, named).
    """
    path = Path(path)
    if not path.is_dir():
        raise FileNotFoundError(f"no RLlib checkpoint directory at {path}")
    file = path / RLLIB_METADATA_FILE
    if not file.is_file():
        raise ValueError(
            f"{path}: no {RLLIB_METADATA_FILE}: not an RLlib checkpoint written by "
            "baselines.rllib.train_rllib_ppo"
        )
    try:
        metadata = json.loads(file.read_text())
    except (json.JSONDecodeError, UnicodeDecodeError) as error:
        raise ValueError(f"{file}: not readable JSON: {error}") from error
    if not isinstance(metadata, dict):
        raise ValueError(f"{file}: expected a JSON object, got {type(metadata).__name__}")
    if metadata.get("format_version") != RLLIB_FORMAT_VERSION:
        raise ValueError(
            f"{file}: format_version {metadata.get('format_version')!r}; this library reads "
            f"version {RLLIB_FORMAT_VERSION}"
        )
    missing = sorted({"kind", "layout", "policies", "agent_to_module"} - set(metadata))
    if missing:
        raise ValueError(f"{file}: missing entries {missing}")
    if metadata["policies"] not in POLICY_MODES:
        raise ValueError(
            f"{file}: policies must be one of {POLICY_MODES}, got {metadata['policies']!r}"
        )
    mapping = metadata["agent_to_module"]
    if not isinstance(mapping, dict) or not mapping:
        raise ValueError(f"{file}: agent_to_module must map agents to module ids, got {mapping!r}")
    layout = metadata["layout"]
    if not isinstance(layout, dict):
        raise ValueError(f"{file}: malformed layout entry {layout!r}")
    try:
        ObservationLayout.from_description(layout)
    except ValueError as error:
        raise ValueError(f"{file}: {error}") from error
    return metadata


def check_rllib_checkpoint(path: Path | str, layout: ObservationLayout) -> dict[str, Any]:
    """The metadata of the RLlib checkpoint at ``path``, checked against ``layout``.

    Needs neither Ray nor torch.

    Raises:
        FileNotFoundError: no such directory.
        ValueError: not a checkpoint of this project, or one trained for another layout.
    """
    path = Path(path)
    metadata = read_rllib_metadata(path)
    try:
        check_trained_layout(ObservationLayout.from_description(metadata["layout"]), layout)
    except ValueError as error:
        raise ValueError(f"{path}: {error}") from error
    return metadata


def load_rllib_policy(
    path: Path | str, env: AgentsEnvLike, *, trust_pickle: bool = False
) -> dict[str, Controller]:
    """One controller per agent of ``env`` from an RLlib checkpoint of :func:`train_rllib_ppo`.

    A ``shared`` checkpoint gives its one module to every agent (any team size with the same
    observation layout); a ``per_robot`` one gives each agent its own module, so the
    environment's agents must be among the trained ones. Modules are read with
    ``RLModule.from_checkpoint`` from their sub-directories, without building an Algorithm.

    Args:
        path: the checkpoint directory.
        env: the environment the controllers will act in.
        trust_pickle: load it although RLlib's modules are pickles, which run arbitrary code
            when loaded; without it the checkpoint is refused.

    Raises:
        FileNotFoundError: no such directory.
        ValueError: no ``trust_pickle``, not a checkpoint of this project, one trained for
            another observation layout or other agents, or a module missing from it.
        ImportError: Ray or RLlib is not installed.
    """
    path = Path(path)
    metadata = check_rllib_checkpoint(path, env.layout)
    mapping: dict[str, str] = metadata["agent_to_module"]
    if metadata["policies"] == "shared":
        wanted = {agent: SHARED_MODULE_ID for agent in env.possible_agents}
    else:
        unknown = sorted(set(env.possible_agents) - set(mapping))
        if unknown:
            raise ValueError(
                f"{path}: agent_to_module has no module for agent(s) {unknown}; the checkpoint "
                f"was trained (per_robot) for {sorted(mapping)}"
            )
        wanted = {agent: mapping[agent] for agent in env.possible_agents}
    # Everything above read JSON only; what follows unpickles.
    if not trust_pickle:
        raise ValueError(f"{path}: an RLlib checkpoint {PICKLE_REFUSAL}")
    _require_rllib()
    from ray.rllib.core import COMPONENT_LEARNER, COMPONENT_LEARNER_GROUP, COMPONENT_RL_MODULE
    from ray.rllib.core.rl_module.rl_module import RLModule

    modules_dir = path / COMPONENT_LEARNER_GROUP / COMPONENT_LEARNER / COMPONENT_RL_MODULE
    policies: dict[str, Controller] = {}
    for module_id in sorted(set(wanted.values())):
        module_dir = modules_dir / module_id
        if not module_dir.is_dir():
            raise ValueError(f"{path}: no RLModule {module_id!r} at {module_dir}")
        module = RLModule.from_checkpoint(module_dir.resolve())
        policies[module_id] = RLlibPolicy(module, env.layout, {**metadata, "module_id": module_id})
    return {agent: policies[module_id] for agent, module_id in wanted.items()}
