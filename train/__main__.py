"""Command lines: ``python -m train <command>``.

Commands: demo, evaluate, ablation, benchmark, collect, bc, dagger, ppo, rllib_ppo.

``python -m train --help`` lists them; ``python -m train <command> --help`` gives the options.
A mistake in the input (an option, a file) is reported on one line with exit status 2;
``--debug`` anywhere on the command line shows its traceback instead (:mod:`train.errors`).
"""

from __future__ import annotations

import json
import sys
from typing import Annotated

import tyro

from train.ablation import AblationArgs, ablation
from train.bc import BCArgs, bc
from train.benchmark import BenchmarkArgs, benchmark
from train.collect import CollectArgs, collect
from train.dagger import DAggerArgs, dagger
from train.demo import DemoArgs, demo
from train.errors import DEBUG_FLAG, input_errors_reported, split_debug_flag
from train.evaluation import EvaluateArgs, evaluate
from train.ppo import PPOArgs, ppo
from train.rllib_ppo import RLlibPPOArgs, rllib_ppo


def main(argv: list[str] | None = None) -> None:
    argv, debug = split_debug_flag(sys.argv[1:] if argv is None else argv)
    with input_errors_reported(debug):
        _run(argv)


def _run(argv: list[str]) -> None:
    args = tyro.cli(
        Annotated[DemoArgs, tyro.conf.subcommand("demo")]
        | Annotated[EvaluateArgs, tyro.conf.subcommand("evaluate")]
        | Annotated[AblationArgs, tyro.conf.subcommand("ablation")]
        | Annotated[BenchmarkArgs, tyro.conf.subcommand("benchmark")]
        | Annotated[CollectArgs, tyro.conf.subcommand("collect")]
        | Annotated[BCArgs, tyro.conf.subcommand("bc")]
        | Annotated[DAggerArgs, tyro.conf.subcommand("dagger")]
        | Annotated[PPOArgs, tyro.conf.subcommand("ppo")]
        | Annotated[RLlibPPOArgs, tyro.conf.subcommand("rllib_ppo")],
        args=argv,
        description=(
            "The project's command lines. An input error is one line on stderr and exit "
            f"status 2; add {DEBUG_FLAG} anywhere for its traceback."
        ),
    )
    if isinstance(args, DemoArgs):
        demo(args)
    elif isinstance(args, AblationArgs):
        ablation(args)
    elif isinstance(args, BenchmarkArgs):
        benchmark(args)
    elif isinstance(args, CollectArgs):
        print(json.dumps(collect(args), indent=2))
    elif isinstance(args, BCArgs):
        print(json.dumps(bc(args), indent=2))
    elif isinstance(args, DAggerArgs):
        print(json.dumps(dagger(args), indent=2))
    elif isinstance(args, PPOArgs):
        print(json.dumps(ppo(args), indent=2))
    elif isinstance(args, RLlibPPOArgs):
        print(json.dumps(rllib_ppo(args), indent=2))
    else:
        print(json.dumps(evaluate(args), indent=2))


if __name__ == "__main__":
    main()
