"""The ``vanet`` command line: ``vanet <command> CONFIG [--set key=value ...] [--out DIR]``.

Each command lives in its own module under :mod:`vanet.app.commands`, which defines ``HELP``,
``add_arguments(parser)`` and ``run(args) -> int``; a module that also defines ``SECTION`` and
``SCHEMA`` tells ``vanet info`` how to read its configs; ``EXAMPLES`` (command lines) end its
``--help``. Errors that vanet raises on purpose, and invalid flags, are printed as one line
(``vanet: error: ...``) with exit status 2.
"""

from __future__ import annotations

import argparse
import importlib
import importlib.util
import math
import sys
from collections.abc import Sequence
from pathlib import Path
from types import ModuleType

from vanet.errors import ConfigError, VanetError

#: Command name -> module. Modules not present (yet) are left out of the parser.
COMMANDS = {
    "info": "vanet.app.commands.info_command",
    "train": "vanet.app.commands.train_command",
    "generate": "vanet.app.commands.generate_command",
    "control": "vanet.app.commands.control_command",
    "reproduce": "vanet.app.commands.reproduce_command",
    "cache": "vanet.app.commands.cache_command",
}


def available_commands() -> dict[str, ModuleType]:
    """The command modules that exist, imported."""
    found = {}
    for name, module in COMMANDS.items():
        if importlib.util.find_spec(module) is not None:
            found[name] = importlib.import_module(module)
    return found


class Parser(argparse.ArgumentParser):
    """An argument parser whose errors are one line: ``vanet: error: ... (see PROG --help)``."""

    def error(self, message: str):  # type: ignore[override]
        """Print the one line and exit with status 2."""
        print(f"vanet: error: {one_line(message)} (see {self.prog} --help)", file=sys.stderr)
        raise SystemExit(2)


def one_line(message: str) -> str:
    """``message`` with line breaks and other control characters escaped."""
    return "".join(c if c.isprintable() else repr(c)[1:-1] for c in message)


def positive_int(text: str) -> int:
    """An argparse type: an integer >= 1."""
    try:
        value = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected an integer >= 1, got {text!r}") from None
    if value < 1:
        raise argparse.ArgumentTypeError(f"must be >= 1, got {value}")
    return value


def positive_float(text: str) -> float:
    """An argparse type: a finite number > 0."""
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a number > 0, got {text!r}") from None
    if not (math.isfinite(value) and value > 0):
        raise argparse.ArgumentTypeError(f"must be a finite number > 0, got {text!r}")
    return value


def add_config_arguments(
    p: argparse.ArgumentParser,
    out: bool = True,
    default: str | None = None,
    example: str = "name=mine",
) -> None:
    """CONFIG (positional or ``--config``), ``--set`` overrides and ``--out``: the shared arguments.

    Read the chosen file with :func:`config_path`.

    Args:
        p: The command's parser.
        out: Whether the command writes a run directory (``--out``).
        default: The config used when none is given.
        example: A valid override of this command's configs, shown in the help of ``--set``.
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
        help=f"override a config value, e.g. --set {example} (repeatable; the value is YAML)",
    )
    if out:
        p.add_argument(
            "--out",
            default=None,
            help="the run directory (default: runs/<name>/): a new or empty directory, or a "
            "previous vanet run, whose files (only those) are replaced",
        )


def config_path(args: argparse.Namespace, default: str | Path | None = None) -> str:
    """The config file named by CONFIG or ``--config`` (else ``default``).

    A relative ``default`` is looked up in the current directory, then beside the package (the
    repository's ``configs/``), so the scripts work from any directory of a checkout.
    """
    path = args.config_option or args.config
    if path is None and default is not None:
        path = default
        beside = Path(__file__).resolve().parents[2] / default
        if not Path(default).is_file() and beside.is_file():
            path = beside
    if path is None:
        raise ConfigError("no config given: pass CONFIG or --config CONFIG")
    return str(path)


def build_parser() -> argparse.ArgumentParser:
    """The top-level parser with one subparser per available command."""
    parser = Parser(
        prog="vanet",
        description=__doc__.splitlines()[0],
        epilog="exit status: 0 done, 2 refused (one line on stderr says why), 130 interrupted",
    )
    sub = parser.add_subparsers(dest="command", required=True, metavar="COMMAND")
    for name, module in available_commands().items():
        examples = getattr(module, "EXAMPLES", ())
        module.add_arguments(
            sub.add_parser(
                name,
                help=module.HELP,
                description=module.HELP,
                epilog="examples:\n" + "\n".join(f"  {e}" for e in examples) if examples else None,
                formatter_class=argparse.RawDescriptionHelpFormatter,
            )
        )
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point of the ``vanet`` console script: the command's exit status."""
    try:
        args = build_parser().parse_args(argv)
    except SystemExit as exc:  # --help (0) or an invalid flag (2, the one line printed)
        return exc.code if isinstance(exc.code, int) else 2
    module = importlib.import_module(COMMANDS[args.command])
    try:
        return int(module.run(args))
    except VanetError as exc:
        print(f"vanet: error: {one_line(str(exc))}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print("vanet: interrupted", file=sys.stderr)
        return 130


if __name__ == "__main__":
    sys.exit(main())
