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
import sys
from collections.abc import Sequence
from types import ModuleType

from vanet.app import signals
from vanet.app.commands.flags import flag_message
from vanet.errors import OptionError, VanetError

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


def build_parser() -> argparse.ArgumentParser:
    """The top-level parser with one subparser per available command."""
    parser = Parser(
        prog="vanet",
        description=__doc__.splitlines()[0],
        epilog="exit status: 0 done, 2 refused or failed (one line on stderr says why), 130 "
        "interrupted (Ctrl-C), 143 terminated (SIGTERM), 129 hung up (SIGHUP)",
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
        with signals.installed():  # SIGTERM and SIGHUP unwind as Ctrl-C does: staging is removed
            return int(module.run(args))
    except OptionError as exc:  # the library names the option, the command line its flag
        return fail(flag_message(exc))
    except VanetError as exc:
        return fail(str(exc))
    except KeyboardInterrupt as exc:
        what = "interrupted" if signals.exit_status(exc) == 130 else f"terminated ({exc})"
        print(f"vanet: {what}", file=sys.stderr)
        return signals.exit_status(exc)
    except MemoryError:
        return fail(OUT_OF_MEMORY)
    except RuntimeError as exc:
        if not out_of_memory(exc):
            raise
        return fail(f"{OUT_OF_MEMORY} ({_first_line(exc)})")
    except OSError as exc:  # the machine, not vanet: a file that cannot be read or written
        where = f"{exc.filename}: " if exc.filename else ""
        return fail(f"{where}{exc.strerror or exc}")


#: The line for an allocation that failed.
OUT_OF_MEMORY = (
    "out of memory: the run needs more memory than this machine has free; ask for fewer goals, "
    "postures or samples"
)


def fail(message: str) -> int:
    """Print ``vanet: error: <message>`` as one line on stderr; the exit status 2."""
    print(f"vanet: error: {one_line(message)}", file=sys.stderr)
    return 2


def out_of_memory(exc: BaseException) -> bool:
    """Whether ``exc`` is torch's (or the C++ runtime's) failure to allocate memory."""
    text = str(exc)
    return "can't allocate memory" in text or "bad_alloc" in text or "not enough memory" in text


def _first_line(exc: BaseException) -> str:
    lines = str(exc).strip().splitlines()
    return lines[0][:200] if lines else type(exc).__name__


if __name__ == "__main__":
    sys.exit(main())
