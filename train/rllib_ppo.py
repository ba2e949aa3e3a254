"""RLlib PPO: ``python -m train rllib_ppo --scenario paper_wall --iterations 50``.

Multi-agent PPO through RLlib (:func:`baselines.rllib.train_rllib_ppo`), one module shared by
the robots (``--policies shared``) or one per robot (``--policies per_robot``). The checkpoint
directory is read back by ``python -m train evaluate --policy runs/rllib_ppo``. Needs the ray
extra (``pip install -e '.[ray]'``); this module imports without it.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path
from typing import Annotated, Any

import tyro

from baselines.rllib import RLlibPPOConfig, train_rllib_ppo
from train.scenario_options import ScenarioOptions


@dataclass(frozen=True, kw_only=True)
class RLlibPPOArgs(ScenarioOptions):
    """Train multi-agent PPO with RLlib, one module shared by the robots or one per robot."""

    out: Path = Path("runs/rllib_ppo")
    """RLlib checkpoint directory to write (an earlier one there is replaced)."""
    progress: bool = True
    """Show a progress bar over iterations, with the latest mean episode return."""
    rllib: Annotated[RLlibPPOConfig, tyro.conf.arg(name="")] = field(default_factory=RLlibPPOConfig)

    def __post_init__(self) -> None:
        if self.out.exists() and not self.out.is_dir():
            raise ValueError(f"RLlibPPOArgs.out must be a directory, {self.out} is a file")


def rllib_ppo(args: RLlibPPOArgs) -> dict[str, Any]:
    """Train, write the checkpoint directory ``args.out`` and return the summary."""
    return train_rllib_ppo(
        args.build_scenario(), args.env, args.rllib, args.out, progress=args.progress
    )
