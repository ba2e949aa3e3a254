"""One registry of policies: the built-in names and the trained-policy file kinds.

Every command that takes a policy (``evaluate``, ``benchmark``, ``demo``, DAgger's expert
measurement, the Gymnasium view through :func:`policy_factory`) resolves it here:

- a **name**: one of :data:`NAMED_POLICIES` (``nmpfc``, ``apf``, ``zero``, ``random``), or a
  factory another installed package registers in the entry-point group
  :data:`envs.gym_env.TEAMMATE_POLICY_GROUP` (the group :mod:`envs.gym_env` reads too);
- a **path**: one of :data:`POLICY_FILES`: ``.pt`` (this project's weights-only checkpoints:
  BC, DAgger, PPO and MAPPO students), ``.zip`` (SB3 PPO models) or an RLlib checkpoint
  directory. The pickled kinds are refused unless ``trust_pickle``, before anything is read.

``tests/baselines/test_registry.py`` fails when a policy class of ``controllers`` or
``baselines`` is reachable from neither table.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from importlib.metadata import entry_points
from pathlib import Path
from typing import Any

from baselines.policy import PICKLE_REFUSAL, LearnedPolicy
from baselines.ppo import load_ppo
from baselines.rllib import RLLIB_METADATA_FILE, RLlibPolicy, load_rllib_policy
from controllers import NMPFC, PotentialField, RandomPolicy, ZeroPolicy
from controllers.protocol import Controller
from envs.gym_env import TEAMMATE_POLICY_GROUP

Controllers = dict[str, Controller]
"""One controller per agent of an environment."""


@dataclass(frozen=True)
class NamedPolicy:
    """A policy built from its name for an environment."""

    build: Callable[[Any, int], Controller]
    """The controller of agent ``i`` of the environment (each agent gets its own: an NMPFC
    keeps its own memory)."""
    produces: tuple[type, ...]
    """The policy classes it builds (checked by the registry test)."""
    summary: str


@dataclass(frozen=True)
class PolicyFile:
    """A kind of trained-policy file."""

    matches: Callable[[Path], bool]
    """Whether a path is of this kind."""
    load: Callable[[Path, Any], Controllers]
    """One controller per agent of the environment, checked against ``env.layout``."""
    pickled: bool
    """Loading it unpickles (runs code from the file): refused unless ``trust_pickle``."""
    produces: tuple[type, ...]
    summary: str


def _shared(load: Callable[[Path, Any], Controller]) -> Callable[[Path, Any], Controllers]:
    """A loader giving every agent the one loaded (memoryless) policy."""
    return lambda path, env: dict.fromkeys(env.possible_agents, load(path, env))


NAMED_POLICIES: dict[str, NamedPolicy] = {
    "nmpfc": NamedPolicy(lambda env, i: NMPFC.from_env(env), (NMPFC,), "the paper's NMPFC expert"),
    "apf": NamedPolicy(
        lambda env, i: PotentialField.from_env(env),
        (PotentialField,),
        "the artificial potential field baseline",
    ),
    "zero": NamedPolicy(lambda env, i: ZeroPolicy(), (ZeroPolicy,), "always the zero action"),
    "random": NamedPolicy(
        lambda env, i: RandomPolicy(seed=i),
        (RandomPolicy,),
        "uniform random actions, agent i's generator seeded with i",
    ),
}
"""The built-in policy names."""


POLICY_FILES: dict[str, PolicyFile] = {
    ".pt": PolicyFile(
        lambda path: path.suffix == ".pt",
        _shared(lambda path, env: load_policy(path, env)),
        False,
        (LearnedPolicy,),
        "this project's weights-only checkpoint (BC, DAgger, PPO, MAPPO students)",
    ),
    ".zip": PolicyFile(
        lambda path: path.suffix == ".zip",
        _shared(lambda path, env: load_policy(path, env, trust_pickle=True)),
        True,
        (LearnedPolicy,),
        "an SB3 PPO model (a pickle)",
    ),
    "rllib": PolicyFile(
        lambda path: path.is_dir(),
        lambda path, env: load_rllib_policy(path, env, trust_pickle=True),
        True,
        (RLlibPolicy,),
        f"an RLlib checkpoint directory with {RLLIB_METADATA_FILE} (pickles)",
    ),
}
"""The trained-policy file kinds, by suffix (``rllib``: a directory)."""


def _entry_point(name: str) -> Callable[[Any], Controller] | None:
    """The factory another package registers under ``name``, if any."""
    entries = [e for e in entry_points(group=TEAMMATE_POLICY_GROUP) if e.name == name]
    return None if not entries else entries[0].load()


def policy_names() -> list[str]:
    """Every policy name :func:`make_controllers` takes (built-in and registered)."""
    registered = {entry.name for entry in entry_points(group=TEAMMATE_POLICY_GROUP)}
    return sorted(set(NAMED_POLICIES) | registered)


def is_policy_name(spec: str) -> bool:
    """Whether ``spec`` is a policy name rather than a path."""
    return spec in NAMED_POLICIES or _entry_point(spec) is not None


def policy_file_kind(path: Path | str) -> str | None:
    """The :data:`POLICY_FILES` key of ``path`` (``None``: no known kind)."""
    path = Path(path)
    for kind, entry in POLICY_FILES.items():
        if entry.matches(path):
            return kind
    return None


def file_kinds_description() -> str:
    """The file kinds, for error messages."""
    return ", ".join(POLICY_FILES)


def check_policy(spec: str, trust_pickle: bool = False) -> None:
    """Raise unless ``spec`` is a policy name or a loadable policy path, reading no file.

    Raises:
        FileNotFoundError: a path (it has a suffix or a folder) where nothing exists.
        ValueError: an unknown name or file kind, or a pickled kind without ``trust_pickle``.
    """
    if is_policy_name(spec):
        return
    path = Path(spec)
    if not path.exists():
        if path.suffix or len(path.parts) > 1:
            raise FileNotFoundError(f"no policy file at {spec}")
        raise ValueError(
            f"unknown policy {spec!r}: use one of {policy_names()} or the path of a policy file "
            f"({file_kinds_description()})"
        )
    kind = policy_file_kind(path)
    if kind is None:
        raise ValueError(
            f"{spec}: unknown policy file type {path.suffix!r}; expected one of "
            f"{file_kinds_description()}"
        )
    if POLICY_FILES[kind].pickled and not trust_pickle:
        what = "an RLlib checkpoint" if kind == "rllib" else "an SB3 .zip"
        raise ValueError(f"{spec}: {what} {PICKLE_REFUSAL}")


def make_controllers(spec: str, env: Any, trust_pickle: bool = False) -> Controllers:
    """One controller per agent of ``env`` for a policy name or a trained-policy path.

    Args:
        spec: a name of :func:`policy_names` or a path of a :data:`POLICY_FILES` kind.
        env: the environment (``possible_agents``, ``layout``, and what a named policy reads).
        trust_pickle: load pickled kinds (SB3 ``.zip``, RLlib directories).

    Raises:
        FileNotFoundError: no such file.
        ValueError: as :func:`check_policy`, or a file that does not load for ``env``'s layout.
    """
    check_policy(spec, trust_pickle)
    if spec in NAMED_POLICIES:
        build = NAMED_POLICIES[spec].build
        return {agent: build(env, i) for i, agent in enumerate(env.possible_agents)}
    factory = _entry_point(spec)
    if factory is not None:
        return {agent: factory(env) for agent in env.possible_agents}
    path = Path(spec)
    kind = policy_file_kind(path)
    assert kind is not None  # check_policy refused any other
    return POLICY_FILES[kind].load(path, env)


def policy_factory(spec: str, *, trust_pickle: bool = False) -> Callable[[Any], Controller]:
    """A factory ``env -> Controller`` for ``spec``, as :class:`envs.gym_env.TargetTrackingGymEnv`
    takes for ``teammate_policy`` (a trained file or any name of :func:`policy_names`).

    Raises:
        FileNotFoundError, ValueError: as :func:`check_policy`, at once.
    """
    check_policy(spec, trust_pickle)
    if spec in NAMED_POLICIES:
        return lambda env: NAMED_POLICIES[spec].build(env, 0)
    factory = _entry_point(spec)
    if factory is not None:
        return factory
    if policy_file_kind(spec) == "rllib":
        raise ValueError(
            f"{spec}: an RLlib checkpoint maps its modules to agents; build its controllers "
            "with make_controllers(spec, env)"
        )
    return lambda env: load_policy(Path(spec), env, trust_pickle=trust_pickle)


def load_policy(path: Path | str, env: Any, *, trust_pickle: bool = False) -> Controller:
    """The trained policy in the file ``path`` as a :class:`controllers.Controller` for ``env``.

    ``.pt`` files are this project's checkpoints (BC, DAgger, PPO and MAPPO students,
    :meth:`LearnedPolicy.load`), read weights-only: no code in them can run. ``.zip`` files are
    SB3 PPO models (:func:`baselines.ppo.load_ppo`), which SB3 unpickles: they are refused
    unless ``trust_pickle``. Either is checked against ``env.layout``. (RLlib directories hold
    one module per agent: :func:`make_controllers`.)

    Raises:
        FileNotFoundError: no such file.
        ValueError: an unknown suffix, a ``.zip`` without ``trust_pickle``, an unreadable file
            or another observation layout.
    """
    path = Path(path)
    if not path.exists():
        raise FileNotFoundError(f"no policy file at {path}")
    if path.suffix == ".pt":
        return LearnedPolicy.load(path, env.layout)
    if path.suffix == ".zip":
        if not trust_pickle:
            raise ValueError(
                f"{path}: an SB3 .zip {PICKLE_REFUSAL}. `python -m train ppo --out X.pt` saves "
                "a student in the safe .pt format."
            )
        return load_ppo(path, env.layout)
    raise ValueError(
        f"{path}: unknown policy file type {path.suffix!r}; expected .pt (BC, DAgger, PPO, "
        "MAPPO) or .zip (SB3 PPO, with trust_pickle)"
    )
