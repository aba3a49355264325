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
from pathlib import Path
from types import ModuleType

from vanet.errors import ConfigError, VanetError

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


def add_config_arguments(
    p: argparse.ArgumentParser, out: bool = True, default: str | None = None
) -> None:
    """CONFIG (positional or ``--config``), ``--set`` overrides and ``--out``: the shared arguments.

    Read the chosen file with :func:`config_path`.
    """
    help_text = "YAML config file" + (f" (default: {default})" if default else "")
    p.add_argument("config", nargs="?", default=None, help=help_text)
    p.add_argument("--config", dest="config_option", metavar="CONFIG", help="same as CONFIG")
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


def config_path(args: argparse.Namespace, default: str | Path | None = None) -> str:
    """The config file named by CONFIG or ``--config`` (else ``default``).

    A relative ``default`` is looked up in the current directory, then beside the package (the
    repository's ``configs/``), so the scripts work from any directory of a checkout.
    """
    path = args.config_option or args.config
    if path is None and default is not None:
        path = default
        beside = Path(__file__).resolve().parents[1] / default
        if not Path(default).is_file() and beside.is_file():
            path = beside
    if path is None:
        raise ConfigError("no config given: pass CONFIG or --config CONFIG")
    return str(path)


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
