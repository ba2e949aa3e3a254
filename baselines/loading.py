"""Reading a trained policy file back: one place that knows every file type.

:func:`load_policy` dispatches on the suffix: ``.pt`` (this project's weights-only checkpoints)
or ``.zip`` (SB3 PPO models, pickles, refused unless ``trust_pickle``). It sits above both
:mod:`baselines.policy` and :mod:`baselines.ppo`, so neither imports the other back.
"""

from __future__ import annotations

from pathlib import Path

from baselines.policy import PICKLE_REFUSAL, EnvLike, LearnedPolicy
from baselines.ppo import load_ppo
from controllers.protocol import Controller


def load_policy(path: Path | str, env: EnvLike, *, trust_pickle: bool = False) -> Controller:
    """The trained policy in ``path`` as a :class:`controllers.Controller` for ``env``.

    ``.pt`` files are this project's checkpoints (BC, DAgger and PPO students,
    :meth:`LearnedPolicy.load`), read weights-only: no code in them can run. ``.zip`` files are
    SB3 PPO models (:func:`baselines.ppo.load_ppo`), which SB3 unpickles: they are refused
    unless ``trust_pickle``. Either is checked against ``env.layout``.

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
        f"{path}: unknown policy file type {path.suffix!r}; expected .pt (BC, DAgger, PPO) or "
        ".zip (SB3 PPO, with trust_pickle)"
    )
