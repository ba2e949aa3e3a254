"""PPO: ``python -m train ppo --scenario paper_wall --timesteps 200000 --out ppo.pt``.

Parameter-sharing PPO on the team (:func:`baselines.train_ppo`), optionally started from a BC or
DAgger checkpoint with ``--init-from bc.pt``. ``--out X.pt`` writes the trained student in the
project's weights-only checkpoint format, which loads without unpickling; ``--out X.zip`` writes
SB3's own model (optimiser included), a pickle that ``evaluate`` and ``benchmark`` load only
with ``--trust-pickle``.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Annotated, Any

import tyro

from baselines import LearnedPolicy, PPOConfig, chosen_vec_env, ppo_student, train_ppo
from envs import ObservationLayout
from envs.files import check_output_file, replace_atomically
from train.scenario_options import LoggingOptions, ScenarioOptions


@dataclass(frozen=True, kw_only=True)
class PPOArgs(ScenarioOptions, LoggingOptions):
    """Train a policy with PPO, every robot sharing it."""

    out: Path = Path("runs/ppo.pt")
    """Where to write the model: ``.pt``, the student as a weights-only checkpoint (safe to load);
    ``.zip``, SB3's pickled model (loads only with ``--trust-pickle``)."""
    init_from: Path | None = None
    """A BC or DAgger checkpoint (.pt) to start from."""
    ppo: Annotated[PPOConfig, tyro.conf.arg(name="")] = field(default_factory=PPOConfig)


def ppo(args: PPOArgs) -> dict[str, Any]:
    """Train, write ``args.out`` and return a summary."""
    if args.out.suffix not in (".pt", ".zip"):
        raise ValueError(f"--out must end in .pt (weights only) or .zip (SB3), got {args.out}")
    check_output_file(args.out, "--out")
    start = time.perf_counter()
    layout = ObservationLayout(args.env.max_team_size, args.env.max_obstacles_observed)
    init = None if args.init_from is None else LearnedPolicy.load(args.init_from, layout)
    model = train_ppo(
        args.build_scenario(),
        args.env,
        args.ppo,
        init_from=init,
        tensorboard_dir=args.tensorboard,
        progress=args.progress,
    )
    if args.out.suffix == ".pt":
        ppo_student(model, layout).save(args.out, kind="ppo")
    else:
        replace_atomically(args.out, model.save)
    return {
        "out": str(args.out),
        "init_from": None if args.init_from is None else str(args.init_from),
        "timesteps": model.num_timesteps,
        "vec_env": chosen_vec_env(args.env, args.ppo),
        "seconds": time.perf_counter() - start,
    }
