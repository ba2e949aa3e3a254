"""Behaviour cloning: ``python -m train bc --demos demos.npz --out bc.pt``.

Trains an SB3 ``ActorCriticPolicy`` on the demonstrations (:func:`baselines.train_bc`) and writes
a checkpoint that ``python -m train evaluate --policy bc.pt`` and ``python -m train ppo
--init-from bc.pt`` read.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Annotated, Any

import tyro

from baselines import BCConfig, load_demonstrations, train_bc
from envs.files import check_output_file
from train.scenario_options import LoggingOptions


@dataclass(frozen=True, kw_only=True)
class BCArgs(LoggingOptions):
    """Train a policy by behaviour cloning."""

    demos: Path
    """Demonstrations file (``python -m train collect``)."""
    out: Path = Path("runs/bc.pt")
    """Checkpoint to write."""
    bc: Annotated[BCConfig, tyro.conf.arg(name="")] = field(default_factory=BCConfig)


def bc(args: BCArgs) -> dict[str, Any]:
    """Train, write ``args.out`` and return the training summary."""
    check_output_file(args.out, "--out")
    start = time.perf_counter()
    demos = load_demonstrations(args.demos)
    result = train_bc(demos, args.bc, tensorboard_dir=args.tensorboard, progress=args.progress)
    result.policy.metadata["demos"] = str(args.demos)
    result.policy.save(args.out, kind="behaviour_cloning")
    return {
        "out": str(args.out),
        "samples": len(demos),
        **result.summary(),
        "seconds": time.perf_counter() - start,
    }
