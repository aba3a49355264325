"""The arguments the commands share: CONFIG, ``--set``, ``--out`` and the argparse types.

Interface layer: flag words live here, in :mod:`vanet.app.cli` and in the command modules only.
"""

from __future__ import annotations

import argparse
import math
from pathlib import Path

from vanet.errors import ConfigError, OptionError

#: The flag of each option the library names in its errors (:class:`~vanet.errors.OptionError`).
FLAGS = {"out": "--out", "override": "--set", "nproc": "--nproc", "only": "--only"}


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


def timeout_seconds(text: str) -> float:
    """An argparse type: a process group's timeout [s], at least ``vanet.parallel``'s minimum."""
    from vanet.parallel.group import MIN_TIMEOUT  # deferred: torch.distributed

    value = positive_float(text)
    if value < MIN_TIMEOUT:
        raise argparse.ArgumentTypeError(
            f"must be at least {MIN_TIMEOUT:g} s (a collective waits half of it; a shorter wait "
            f"takes a busy process for a lost one), got {text}"
        )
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
        beside = Path(__file__).resolve().parents[3] / default
        if not Path(default).is_file() and beside.is_file():
            path = beside
    if path is None:
        raise ConfigError("no config given: pass CONFIG or --config CONFIG")
    return str(path)


def flag_message(exc: OptionError) -> str:
    """The one line of an :class:`~vanet.errors.OptionError` with its option named by its flag.

    ``out runs/x: is a file`` reads ``--out runs/x: is a file``; an option without a flag (an
    environment variable such as ``WORLD_SIZE``) keeps its name.
    """
    return exc.worded(FLAGS.get(exc.option))
