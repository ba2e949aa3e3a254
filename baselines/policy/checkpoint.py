"""Checkpoint I/O of the learned policies: the weights-only ``.pt`` format.

A checkpoint (``.pt``, ``torch.save``; read back with ``torch.load(weights_only=True)``) is a
dict, format version 1:

=================  =================================================================
key                content
=================  =================================================================
format_version     1 (:data:`CHECKPOINT_VERSION`)
kind               what trained it: ``behaviour_cloning``, ``dagger`` or ``ppo``
state_dict         the ``ActorCriticPolicy`` state dict (CPU tensors)
state_dict_sha256  SHA-256 of the state dict's tensors, to detect corrupted bytes
layout             the observation layout (:meth:`ObservationLayout.describe`):
                   ``version``, ``max_team_size``, ``max_obstacles``, ``size`` and
                   ``fields`` (every field's name and shape, in order)
net_arch           ``{"pi": [...], "vf": [...]}`` hidden layer sizes
activation         ``tanh`` or ``relu``
metadata           training summary (plain JSON values)
=================  =================================================================

Checkpoints written before the layout's version and fields were recorded hold only its sizes;
they are read as layout version 1, whose fields are this library's.
"""

from __future__ import annotations

import hashlib
import json
import pickle
import zipfile
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import torch
from stable_baselines3.common.policies import ActorCriticPolicy

from baselines.policy.architecture import PolicyArchitecture, build_policy
from envs.files import replace_atomically
from envs.layout import ObservationLayout

CHECKPOINT_VERSION = 1
"""Version of the checkpoint format this module writes and reads."""


@dataclass(frozen=True)
class Checkpoint:
    """What a checkpoint holds, read back and checked."""

    network: ActorCriticPolicy
    layout: ObservationLayout
    architecture: PolicyArchitecture
    metadata: dict[str, Any]
    """The training summary, with the checkpoint's ``kind``."""


def check_trained_layout(trained: ObservationLayout, layout: ObservationLayout) -> None:
    """Raise ``ValueError`` when a policy ``trained`` for one observation layout is given
    another (``layout``, the environment's)."""
    if (trained.max_team_size, trained.max_obstacles) != (
        layout.max_team_size,
        layout.max_obstacles,
    ):
        raise ValueError(
            f"the policy was trained for observation size {trained.size} (max_team_size="
            f"{trained.max_team_size}, max_obstacles={trained.max_obstacles}) but the environment "
            f"has {layout.size} (max_team_size={layout.max_team_size}, max_obstacles="
            f"{layout.max_obstacles})"
        )


def write_checkpoint(
    path: Path,
    network: ActorCriticPolicy,
    layout: ObservationLayout,
    architecture: PolicyArchitecture,
    kind: str,
    metadata: dict[str, Any],
) -> None:
    """Write a checkpoint (the format of the module docstring), atomically.

    Args:
        path: destination ``.pt`` file.
        network: the trained network.
        layout: the observation layout it was built for.
        architecture: its shape.
        kind: what trained the policy, e.g. ``behaviour_cloning``.
        metadata: training summary (plain JSON values).
    """
    state = {name: tensor.detach().cpu() for name, tensor in network.state_dict().items()}
    checkpoint = {
        "format_version": CHECKPOINT_VERSION,
        "kind": kind,
        "state_dict": state,
        "state_dict_sha256": _state_digest(state),
        "layout": layout.describe(),
        "net_arch": architecture.net_arch,
        "activation": architecture.activation,
        # Through JSON so that only plain values reach the weights-only unpickler.
        "metadata": json.loads(json.dumps(metadata)),
    }
    replace_atomically(path, lambda temporary: torch.save(checkpoint, temporary))


def read_checkpoint(path: Path, layout: ObservationLayout | None = None) -> Checkpoint:
    """Read a checkpoint written by :func:`write_checkpoint`.

    Args:
        path: the ``.pt`` file.
        layout: if given, the observation layout the policy must have been built for.

    Raises:
        FileNotFoundError: no such file.
        ValueError: a truncated or corrupt file, another format version, a missing entry,
            weights that do not match the recorded network, or another observation layout.
    """
    path = Path(path)
    if not path.is_file():
        raise FileNotFoundError(f"no policy checkpoint at {path}")
    try:
        checkpoint = torch.load(path, map_location="cpu", weights_only=True)
    except (
        RuntimeError,
        EOFError,
        OSError,
        pickle.UnpicklingError,
        zipfile.BadZipFile,
    ) as error:
        first_line = (str(error).splitlines() or [type(error).__name__])[0]
        raise ValueError(
            f"{path}: not a readable policy checkpoint (truncated or corrupt?): {first_line}"
        ) from error
    try:
        return _from_checkpoint(checkpoint, layout)
    except (ValueError, TypeError, KeyError, AttributeError) as error:
        raise ValueError(f"{path}: {error}") from error


def _from_checkpoint(checkpoint: Any, layout: ObservationLayout | None) -> Checkpoint:
    if not isinstance(checkpoint, dict) or "format_version" not in checkpoint:
        raise ValueError("no format_version entry: not a policy checkpoint")
    if checkpoint["format_version"] != CHECKPOINT_VERSION:
        raise ValueError(
            f"checkpoint format version {checkpoint['format_version']!r}; this library "
            f"reads version {CHECKPOINT_VERSION}"
        )
    missing = sorted(
        {"state_dict", "state_dict_sha256", "layout", "net_arch", "activation", "metadata"}
        - set(checkpoint)
    )
    if missing:
        raise ValueError(f"missing entries {missing}")
    mine = ObservationLayout.from_description(checkpoint["layout"])
    if layout is not None:
        check_trained_layout(mine, layout)
    state = checkpoint["state_dict"]
    if _state_digest(state) != checkpoint["state_dict_sha256"]:
        raise ValueError("the weights do not match their checksum: the file is corrupted")
    # A checksum only proves the bytes are the ones saved; NaN weights (a diverged run)
    # would otherwise fail later, blamed on the first robot's action.
    for name, tensor in state.items():
        if tensor.is_floating_point() and not bool(torch.isfinite(tensor).all()):
            raise ValueError(f"the weights {name!r} hold NaN or inf")
    net_arch = checkpoint["net_arch"]
    if net_arch["pi"] != net_arch["vf"]:
        raise ValueError(f"net_arch pi and vf differ: {net_arch}")
    architecture = PolicyArchitecture(
        hidden_sizes=tuple(net_arch["pi"]), activation=checkpoint["activation"]
    )
    policy = build_policy(mine, architecture)
    try:
        policy.load_state_dict(state)
    except RuntimeError as error:
        raise ValueError(f"the weights do not fit net_arch {net_arch}: {error}") from error
    metadata = {"kind": checkpoint.get("kind"), **checkpoint["metadata"]}
    return Checkpoint(policy, mine, architecture, metadata)


def _state_digest(state: dict[str, torch.Tensor]) -> str:
    """SHA-256 over the names, shapes, dtypes and bytes of a state dict's tensors."""
    digest = hashlib.sha256()
    for name in sorted(state):
        tensor = state[name].detach().cpu().contiguous()
        digest.update(f"{name}:{tuple(tensor.shape)}:{tensor.dtype};".encode())
        digest.update(tensor.numpy().tobytes())
    return digest.hexdigest()


PICKLE_REFUSAL = (
    "is a pickle, which runs arbitrary code when it is loaded. Load it only if you trust its "
    "origin, with trust_pickle=True (on the command line: --trust-pickle)"
)
"""Why a pickled policy format is refused by default (the end of the error message)."""
