"""``train collect``'s labelling rate with the expert on central differences against the analytic
gradient (``NMPFCConfig.gradient``), alternating rounds on the same seeds.

    python benchmarks/collect_gradient_ab.py [--rounds 3] [--episodes 16] [--time-limit-s 5]

Each round rolls out ``episodes`` paper_wall episodes in as many worlds in lockstep (seeds 0 ..
episodes - 1, one batched NMPFC solve per step, :func:`baselines.rollout.roll_out`) once per
gradient and prints transitions per second. The first round includes numba's compilation.
"""

from __future__ import annotations

import argparse
import time
from typing import Any
from unittest import mock

from baselines import rollout
from controllers import NMPFC
from envs import EnvConfig, get_scenario

GRADIENTS = ("differences", "analytic")


def expert_on(gradient: str) -> Any:
    """A stand-in for ``NMPFC.from_env`` that sets the expert's gradient."""
    from_env = NMPFC.from_env

    def build(env: Any, **overrides: Any) -> NMPFC:
        return from_env(env, **{"gradient": gradient, **overrides})

    return build


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--rounds", type=int, default=3)
    parser.add_argument("--episodes", type=int, default=16)
    parser.add_argument("--time-limit-s", type=float, default=5.0)
    args = parser.parse_args()
    scenario = get_scenario("paper_wall", time_limit_s=args.time_limit_s)
    seeds = tuple(range(args.episodes))
    for round_ in range(args.rounds):
        for gradient in GRADIENTS:
            expert = type("Expert", (), {"from_env": staticmethod(expert_on(gradient))})
            with mock.patch.object(rollout, "NMPFC", expert):
                start = time.perf_counter()
                demos = rollout.roll_out(scenario, EnvConfig(), seeds, num_envs=args.episodes)
                seconds = time.perf_counter() - start
            print(
                f"round {round_} {gradient:11s} {len(demos)} transitions in {seconds:.1f} s: "
                f"{len(demos) / seconds:.0f} transitions/s",
                flush=True,
            )


if __name__ == "__main__":
    main()
