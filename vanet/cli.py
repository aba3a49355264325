"""The ``vanet`` command line: ``vanet <command> CONFIG [--set key=value ...] [--out DIR]``.

Each command lives in its own module under :mod:`vanet.commands`, which defines ``HELP``,
``add_arguments(parser)`` and ``run(args) -> int``; a module that also defines ``SECTION`` and
``SCHEMA`` tells ``vanet info`` how to read its configs. Errors that vanet raises on purpose are
printed as one line (``vanet: error: ...``) with exit status 2.
"""

from __future__ import annotations

import argparse
import importlib
import importlib.util
import sys
from collections.abc import Sequence
from types import ModuleType

from vanet.errors import VanetError

#: Command name -> module. Modules not present (yet) are left out of the parser.
COMMANDS = {
    "info": "vanet.commands.info",
    "train": "vanet.commands.train",
    "generate": "vanet.commands.generate",
    "control": "vanet.commands.control",
    "reproduce": "vanet.commands.reproduce",
}


def available_commands() -> dict[str, ModuleType]:
    """The command modules that exist, imported."""
    found = {}
    for name, module in COMMANDS.items():
        if importlib.util.find_spec(module) is not None:
            found[name] = importlib.import_module(module)
    return found


def add_config_arguments(p: argparse.ArgumentParser, out: bool = True) -> None:
    """CONFIG, ``--set`` overrides and ``--out``: the arguments the commands share."""
    p.add_argument("config", help="YAML config file")
    p.add_argument(
        "--set",
        dest="overrides",
        action="append",
        default=[],
        metavar="KEY=VALUE",
        help="override a config value, e.g. --set solver.max_steps=500 (repeatable)",
    )
    if out:
        p.add_argument("--out", default=None, help="output directory (default: runs/<name>/)")


def build_parser() -> argparse.ArgumentParser:
    """The top-level parser with one subparser per available command."""
    parser = argparse.ArgumentParser(prog="vanet", description=__doc__.splitlines()[0])
    sub = parser.add_subparsers(dest="command", required=True, metavar="COMMAND")
    for name, module in available_commands().items():
        module.add_arguments(sub.add_parser(name, help=module.HELP, description=module.HELP))
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point of the ``vanet`` console script."""
    args = build_parser().parse_args(argv)
    module = importlib.import_module(COMMANDS[args.command])
    try:
        return int(module.run(args))
    except VanetError as exc:
        print(f"vanet: error: {exc}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print("vanet: interrupted", file=sys.stderr)
        return 130


if __name__ == "__main__":
    sys.exit(main())
