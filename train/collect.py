"""Expert data: ``python -m train collect --scenario paper_wall --episodes 20 --out demos.npz``.

Runs ``num_envs`` environments in lockstep and labels every robot-step with one batched NMPFC
solve (:func:`baselines.roll_out`); writes the format of :mod:`baselines.dataset`.
"""

from __future__ import annotations

import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from baselines import roll_out, save_demonstrations
from train.scenario_options import ScenarioOptions


@dataclass(frozen=True, kw_only=True)
class CollectArgs(ScenarioOptions):
    """Collect NMPFC demonstrations."""

    episodes: int = 20
    """Number of episodes; episode k is reset with seed ``seed + k``."""
    seed: int = 0
    num_envs: int = 4
    """Environments run in lockstep (one batched NMPFC solve per step)."""
    out: Path = Path("runs/demos.npz")
    """Demonstrations file to write."""
    progress: bool = True
    """Show a progress bar."""

    def __post_init__(self) -> None:
        for name in ("episodes", "num_envs"):
            if getattr(self, name) < 1:
                raise ValueError(
                    f"CollectArgs.{name} must be at least 1, got {getattr(self, name)}"
                )


def collect(args: CollectArgs) -> dict[str, Any]:
    """Collect, write ``args.out`` and return a summary of the data."""
    start = time.perf_counter()
    scenario = args.build_scenario()
    demos = roll_out(
        scenario,
        args.env,
        [args.seed + k for k in range(args.episodes)],
        num_envs=args.num_envs,
        progress=args.progress,
    )
    save_demonstrations(demos, args.out)
    return {
        "out": str(args.out),
        "scenario": scenario.name,
        "episodes": demos.n_episodes,
        "samples": len(demos),
        "observation_size": demos.layout.size,
        "mean_stage_cost": float(np.mean(demos.cost_terms.sum(axis=1))),
        "seconds": time.perf_counter() - start,
    }
