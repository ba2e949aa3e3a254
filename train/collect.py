"""Expert data: ``python -m train collect --scenario paper_wall --episodes 20 --out demos.npz``.

Runs ``num_envs`` environments in lockstep and labels every robot-step with one batched NMPFC
solve (:func:`baselines.roll_out`); writes the format of :mod:`baselines.dataset`. With
``--backend ray`` each chunk of ``num_envs`` episodes is a Ray task (:func:`roll_out_on`); the
file is byte for byte the one the local backend writes.
"""

from __future__ import annotations

import time
import uuid
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Annotated, Any

import numpy as np
import tyro

from baselines import Demonstrations, LearnedPolicy, roll_out, save_demonstrations
from baselines.rollout import check_roll_out_arguments
from controllers import Controller
from envs import EnvConfig, Scenario
from envs.files import check_output_file
from train.backends import (
    BackendOptions,
    ShippedPath,
    built_once,
    pack_learned_policy,
    run_jobs,
)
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
    backend: Annotated[BackendOptions, tyro.conf.arg(name="")] = field(
        default_factory=BackendOptions
    )
    """Where the episodes run (``--backend ray``: a Ray task per ``num_envs`` episodes)."""

    def __post_init__(self) -> None:
        for name in ("episodes", "num_envs"):
            if getattr(self, name) < 1:
                raise ValueError(
                    f"CollectArgs.{name} must be at least 1, got {getattr(self, name)}"
                )


def collect(args: CollectArgs) -> dict[str, Any]:
    """Collect, write ``args.out`` and return a summary of the data."""
    check_output_file(args.out, "--out")
    start = time.perf_counter()
    scenario = args.build_scenario()
    demos = roll_out_on(
        args.backend,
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


@dataclass(frozen=True, eq=False)
class RolloutSetup:
    """What every chunk of one :func:`roll_out_on` call shares; jobs are chunks of seeds."""

    scenario: Scenario
    env_config: EnvConfig
    student: Controller | bytes | None
    """The mixed-in student: a packed :class:`baselines.LearnedPolicy` checkpoint, or any other
    controller as itself (pickled by Ray)."""
    beta: float
    mixing_seed: int
    num_envs: int
    iteration: int
    token: str = field(default_factory=lambda: uuid.uuid4().hex)


def _student(setup: RolloutSetup) -> Controller | None:
    if not isinstance(setup.student, bytes):
        return setup.student
    payload = setup.student

    def load() -> tuple[Controller, ShippedPath]:
        shipped = ShippedPath(payload)
        return LearnedPolicy.load(shipped.path), shipped

    return built_once(setup.token, load)[0]


def roll_out_chunk(setup: RolloutSetup, seeds: tuple[int, ...]) -> Demonstrations:
    """:func:`baselines.roll_out` of one chunk of episodes (a Ray task)."""
    return roll_out(
        setup.scenario,
        setup.env_config,
        seeds,
        student=_student(setup),
        beta=setup.beta,
        mixing_seed=setup.mixing_seed,
        num_envs=setup.num_envs,
        iteration=setup.iteration,
    )


def roll_out_on(
    backend: BackendOptions,
    scenario: Scenario,
    env_config: EnvConfig,
    seeds: Sequence[int],
    *,
    student: Controller | None = None,
    beta: float = 1.0,
    mixing_seed: int = 0,
    num_envs: int = 4,
    iteration: int = 0,
    progress: bool = False,
) -> Demonstrations:
    """:func:`baselines.roll_out` on ``backend``, with the same arguments and the same rows.

    On Ray every ``num_envs`` consecutive seeds are one task; the chunks' rows are joined in
    seed order (an episode's rows depend only on its seed, see :mod:`baselines.rollout`).
    """
    if backend.is_local:
        return roll_out(
            scenario,
            env_config,
            seeds,
            student=student,
            beta=beta,
            mixing_seed=mixing_seed,
            num_envs=num_envs,
            iteration=iteration,
            progress=progress,
        )
    check_roll_out_arguments(seeds, student, beta, num_envs)
    shipped: Controller | bytes | None = student
    if isinstance(student, LearnedPolicy) and beta < 1.0:
        shipped = pack_learned_policy(student)
    setup = RolloutSetup(
        scenario=scenario,
        env_config=env_config,
        student=shipped if beta < 1.0 else None,
        beta=beta,
        mixing_seed=mixing_seed,
        num_envs=num_envs,
        iteration=iteration,
    )
    chunks = [tuple(seeds[i : i + num_envs]) for i in range(0, len(seeds), num_envs)]
    description = f"rollouts on {scenario.name}" if progress else None
    parts = run_jobs(roll_out_chunk, setup, chunks, backend, description)
    return parts[0].concatenate(*parts[1:])
