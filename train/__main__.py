"""Command lines: ``python -m train demo|evaluate|ablation ...`` (``--help`` on each)."""

from __future__ import annotations

import json
from typing import Annotated

import tyro

from train.ablation import AblationArgs, ablation
from train.demo import DemoArgs, demo
from train.evaluation import EvaluateArgs, evaluate


def main() -> None:
    args = tyro.cli(
        Annotated[DemoArgs, tyro.conf.subcommand("demo")]
        | Annotated[EvaluateArgs, tyro.conf.subcommand("evaluate")]
        | Annotated[AblationArgs, tyro.conf.subcommand("ablation")]
    )
    if isinstance(args, DemoArgs):
        demo(args)
    elif isinstance(args, AblationArgs):
        ablation(args)
    else:
        print(json.dumps(evaluate(args), indent=2))


if __name__ == "__main__":
    main()
