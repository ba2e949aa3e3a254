"""Command lines: ``nmpfc-tracking <command>`` (console script), ``python -m train <command>``.

Commands: demo, evaluate, ablation, benchmark, collect, bc, dagger, ppo, rllib_ppo, mappo,
export-minari.

``--help`` lists them; ``<command> --help`` gives the options. Only the chosen command's module is
imported (torch, SB3 and matplotlib are not loaded to list the commands), and the command list
is read from the modules' source, so that the list and the commands cannot drift apart.
A mistake in the input (an option, a file) is reported on one line with exit status 2;
``--debug`` anywhere on the command line shows its traceback instead (:mod:`train.errors`).
"""

from __future__ import annotations

import ast
import importlib
import importlib.util
import json
import os
import sys
from collections.abc import Sequence
from dataclasses import dataclass

import train
from train.errors import DEBUG_FLAG, input_errors_reported, split_debug_flag


@dataclass(frozen=True)
class Command:
    """Where a command lives: ``module.args_class`` is its tyro dataclass, ``module.function``
    runs it, and its result is printed as JSON when ``prints_json``."""

    module: str
    args_class: str
    function: str
    prints_json: bool = True


COMMANDS: dict[str, Command] = {
    "demo": Command("train.demo", "DemoArgs", "demo", prints_json=False),
    "evaluate": Command("train.evaluation", "EvaluateArgs", "evaluate"),
    "ablation": Command("train.ablation", "AblationArgs", "ablation", prints_json=False),
    "benchmark": Command("train.benchmark", "BenchmarkArgs", "benchmark", prints_json=False),
    "collect": Command("train.collect", "CollectArgs", "collect"),
    "bc": Command("train.bc", "BCArgs", "bc"),
    "dagger": Command("train.dagger", "DAggerArgs", "dagger"),
    "ppo": Command("train.ppo", "PPOArgs", "ppo"),
    "rllib_ppo": Command("train.rllib_ppo", "RLlibPPOArgs", "rllib_ppo"),
    "mappo": Command("train.mappo", "MAPPOArgs", "mappo"),
    "export-minari": Command("train.export_minari", "ExportMinariArgs", "export_minari"),
}


def program_name() -> str:
    """How the user called us: ``python -m train`` or the console script's name."""
    invoked = os.path.basename(sys.argv[0]) if sys.argv and sys.argv[0] else ""
    return "python -m train" if invoked in ("", "__main__.py", "-m", "-c") else invoked


def summary_line(command: Command) -> str:
    """First docstring line of the command's dataclass, read without importing its module."""
    spec = importlib.util.find_spec(command.module)
    if spec is None or spec.origin is None:
        return ""
    with open(spec.origin, encoding="utf-8") as source:
        tree = ast.parse(source.read())
    for node in tree.body:
        if isinstance(node, ast.ClassDef) and node.name == command.args_class:
            doc = ast.get_docstring(node) or ""
            return doc.splitlines()[0].replace("``", "") if doc else ""
    return ""


def usage(prog: str) -> str:
    width = max(len(name) for name in COMMANDS)
    lines = [
        f"usage: {prog} [-h] COMMAND [OPTIONS]",
        "",
        "Multi-robot active target tracking: the NMPFC expert, learned policies, evaluation.",
        "",
        "commands:",
        *(f"  {name:<{width}}  {summary_line(c)}" for name, c in COMMANDS.items()),
        "",
        f"Run '{prog} COMMAND --help' for the options of a command. An input error is one line",
        f"on stderr and exit status 2; add {DEBUG_FLAG} anywhere for its traceback.",
    ]
    return "\n".join(lines)


def main(argv: Sequence[str] | None = None) -> None:
    """Parse ``argv`` (default ``sys.argv[1:]``), run the command, print its result.

    A ``ValueError`` or ``FileNotFoundError`` from the input is one line on stderr and exit
    status 2, unless :data:`train.errors.DEBUG_FLAG` is given (:mod:`train.errors`).
    """
    train.check_package_names()
    argv, debug = split_debug_flag(list(sys.argv[1:] if argv is None else argv))
    prog = program_name()
    if not argv or argv[0] in ("-h", "--help"):
        print(usage(prog))
        raise SystemExit(0 if argv else 2)
    name, rest = argv[0], argv[1:]
    if name not in COMMANDS:
        print(f"{prog}: unknown command {name!r}; commands: {', '.join(COMMANDS)}", file=sys.stderr)
        raise SystemExit(2)
    command = COMMANDS[name]
    import tyro

    with input_errors_reported(debug):
        module = importlib.import_module(command.module)
        args = tyro.cli(getattr(module, command.args_class), args=rest, prog=f"{prog} {name}")
        result = getattr(module, command.function)(args)
    if command.prints_json:
        print(json.dumps(result, indent=2))


if __name__ == "__main__":
    main()
