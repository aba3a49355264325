"""Run directories: where a command writes, what vanet owns there, and one writer at a time.

The rule for a run directory (given, or the default ``runs/<name>/`` under the current
directory): **a run never deletes, moves or overwrites anything vanet did not write.** A run directory carries a
marker, ``.vanet-run``, listing by name the entries vanet wrote there, each added at the moment
vanet writes it; whatever else is there (your notes, added before, during or after a run, also
after a crash) is never touched. The run directory may be

- a path that does not exist yet, in an existing, writable directory (only the default
  ``runs/`` is created when missing);
- an empty directory;
- a previous vanet run (the marker is there): the entries that run wrote are replaced.

Everything else is refused before any computation, with one line naming the place and the reason
(:class:`~vanet.errors.OutputError`): a file, a directory that is not empty and not a vanet run,
the current directory or one above it, a path under ``/proc``, ``/sys`` or ``/dev``, a missing,
read-only or non-directory parent, a symbolic link loop, a name longer than the filesystem allows,
and a directory another vanet process is writing (each run holds a lock on its run directory).

A run writes into a hidden staging sibling (``.<name>.XXXXXXXX.staging``) and moves its entries
into place only when it succeeds, so an error, Ctrl-C, SIGTERM or SIGHUP never leaves a
half-written run behind; a staging directory left by a process killed outright (``kill -9``) is
removed by the next run of the same name there. Training writes into its run directory in place
(:func:`run_in_place`), so that an interrupted run keeps its checkpoint to resume from. A write
that fails (disk full, permissions) is one line too (:func:`write_failure`); what was complete
stays complete.
"""

from __future__ import annotations

import contextlib
import errno
import glob
import json
import os
import shutil
import tempfile
from collections.abc import Iterable, Iterator
from pathlib import Path
from typing import Any

from vanet.app.run_lock import check_unlocked, free, locked
from vanet.errors import OutputError
from vanet.io import dump_yaml
from vanet.uninterruptible import uninterruptible

#: The marker of a vanet run directory: JSON with the entries vanet wrote there.
MARKER = ".vanet-run"
#: The ending of a staging directory's name.
STAGING = ".staging"
#: Kernel filesystems: nothing is written there.
_KERNEL = (Path("/proc"), Path("/sys"), Path("/dev"))
#: Characters of a run's name kept in its staging directory's name (the name limit is 255).
_SHORT = 160
#: Room for the longest path vanet writes inside a run directory (TensorBoard's event files).
_INSIDE = 128


def default_root() -> Path:
    """``runs/`` under the current directory: where runs go when none is given."""
    return Path("runs")


def default_out(name: str) -> Path:
    """``runs/<name>`` under the current directory."""
    return default_root() / name


def out_directory(given: str | None, name: str) -> Path:
    """The run directory of a command: ``given`` or ``runs/<name>/``, checked up front.

    Raises:
        OutputError: The rule of this module refuses it (see :func:`check_out`).
    """
    out = Path(given) if given is not None else default_out(name)
    check_out(out, parents=given is None)
    return out


def shown(out: str | Path) -> str:
    """``out`` as a summary names it: absolute, ending in ``/`` (the default ``runs/`` is relative)."""
    return os.path.join(os.path.abspath(out), "")


# -- the marker ---------------------------------------------------------------------------------


def _read_marker(path: Path) -> list[str] | None:
    """The entries the marker of directory ``path`` lists (None without a marker)."""
    marker = path / MARKER
    if not marker.is_file():
        return None
    try:
        data = json.loads(marker.read_text())
        entries = data["entries"]
        if not isinstance(entries, list) or not all(isinstance(e, str) for e in entries):
            raise TypeError
    except (OSError, ValueError, KeyError, TypeError):
        raise OutputError(path, f"its {MARKER} is unreadable; remove it by hand") from None
    return entries


def _write_marker(path: Path, entries: Iterable[str], kind: str = "run directory") -> None:
    """Write the marker of ``path`` atomically (a killed process leaves the old or the new one)."""
    data = {"vanet": kind, "entries": sorted(set(entries))}
    tmp = path / f"{MARKER}.tmp"
    tmp.write_text(json.dumps(data, indent=1) + "\n")
    os.replace(tmp, path / MARKER)


def _present(path: Path) -> set[str]:
    return {p.name for p in path.iterdir()} - {MARKER, f"{MARKER}.tmp"}


def owned(path: str | Path) -> set[str] | None:
    """The entries of directory ``path`` that vanet wrote (None: not a vanet run directory)."""
    path = Path(path)
    entries = _read_marker(path)
    return None if entries is None else _present(path) & set(entries)


def wrote(path: str | Path, name: str) -> bool:
    """Whether vanet wrote the entry ``name`` of the run directory ``path`` (and it is there)."""
    path = Path(path)
    return path.is_dir() and name in (owned(path) or set())


def _foreign(path: Path) -> list[str]:
    """The entries in ``path`` (and in the vanet runs nested in it) that vanet did not write."""
    mine = owned(path) or set()
    found = sorted(_present(path) - mine)
    for name in sorted(mine):
        sub = path / name
        if sub.is_dir() and not sub.is_symlink() and (sub / MARKER).is_file():
            found += [f"{name}/{f}" for f in _foreign(sub)]
    return found


def _clear(path: Path, names: Iterable[str]) -> None:
    """Delete the entries ``names`` of ``path`` that vanet wrote; a nested vanet run keeps the rest."""
    for name in sorted(names):
        sub = path / name
        if sub.is_dir() and not sub.is_symlink():
            if (sub / MARKER).is_file() and _foreign(sub):
                _clear(sub, owned(sub) or ())
                _write_marker(sub, ())
                continue
            shutil.rmtree(sub)
        else:
            sub.unlink(missing_ok=True)


def _listing(names: list[str]) -> str:
    shown = ", ".join(names[:3])
    return shown + (f" and {len(names) - 3} more" if len(names) > 3 else "")


# -- checks up front ----------------------------------------------------------------------------


def check_out(out: str | Path, parents: bool = False) -> None:
    """Refuse ``out`` as a run directory, up front and with one line, where the rule forbids it.

    Args:
        out: The run directory (the one given, or the default ``runs/<name>/``).
        parents: Create missing parents (the default ``runs/``); a given directory needs an
            existing parent.

    Raises:
        OutputError: ``out`` is not a place for a run (see the module docstring).
    """
    real = check_destination(out, parents)
    if real.is_dir():
        check_unlocked(real, out)  # the real cause of a refusal below, were it not first
        present = _present(real)
        if owned(real) is None and present:
            held = _listing(sorted(present))
            why = f"directory is not empty and not a vanet run (holds {held})"
            raise OutputError(out, f"{why}; name a new or empty one")


def _resolved(path: Path, given: str) -> Path:
    """``path`` through its symbolic links; a loop or an over-long name is one line."""
    try:
        return path.resolve()
    except RuntimeError:  # Python < 3.13: "Symlink loop from ..."
        raise OutputError(given, "is a symbolic link loop") from None
    except OSError as exc:
        if exc.errno == errno.ELOOP:
            raise OutputError(given, "is a symbolic link loop") from None
        raise OutputError(given, str(exc.strerror)) from None


def _exists(path: Path) -> bool:
    try:
        return path.exists()
    except OSError:  # ENAMETOOLONG: not there either
        return False


def _check_length(real: Path, given: str) -> None:
    """Refuse a path whose names or length the filesystem cannot hold (ENAMETOOLONG)."""
    existing = next((p for p in (real, *real.parents) if _exists(p)), Path(real.anchor))
    try:
        name_max = os.pathconf(existing, "PC_NAME_MAX")
        path_max = os.pathconf(existing, "PC_PATH_MAX")
    except (OSError, ValueError):
        name_max, path_max = 255, 4096
    for part in real.parts:
        size = len(os.fsencode(part))
        if size > name_max:
            raise OutputError(
                given, f"a name of {size} bytes; the filesystem allows at most {name_max}"
            )
    if len(os.fsencode(str(real))) + _INSIDE > path_max:
        size = len(os.fsencode(str(real)))
        need = f"the files inside need it under {path_max - _INSIDE}"
        raise OutputError(given, f"the path is too long ({size} bytes; {need})")


def check_destination(out: str | Path, parents: bool = False) -> Path:
    """Refuse ``out`` as a directory to write into, whatever it holds.

    Refused: a file, a path under a kernel filesystem, the current directory or one above it, a
    missing (unless ``parents``), read-only or non-directory parent, a symbolic link loop or to
    nothing, a name or path longer than the filesystem allows.

    Returns:
        ``out`` resolved through symbolic links.

    Raises:
        OutputError: One line naming the directory and the reason.
    """
    given = str(out)
    if not given:
        raise OutputError("", "empty path")
    if "\x00" in given:
        raise OutputError(repr(given), "holds a NUL character")
    path = Path(os.path.abspath(out))
    _check_length(path, given)
    real = _resolved(path, given)
    _check_length(real, given)
    for kernel in _KERNEL:
        if real == kernel or kernel in real.parents:
            raise OutputError(given, f"under {kernel}, a kernel filesystem, not for files")
    cwd = Path.cwd().resolve()
    if real == cwd or real in cwd.parents:
        raise OutputError(given, "is the current directory or contains it; name a new directory")
    if path.is_symlink() and not real.exists():
        raise OutputError(given, f"is a symbolic link to nothing ({os.readlink(path)})")
    if real.exists():
        if not real.is_dir():
            raise OutputError(
                given, "is a file, not a directory (vanet overwrites only what it wrote)"
            )
        _probe(real, given)
        _probe(real.parent, given)
        return real
    parent = real.parent
    if not parent.exists() and parents:
        while not parent.exists():
            parent = parent.parent
    elif not parent.exists():
        raise OutputError(given, f"its parent {parent} does not exist (create it first)")
    if not parent.is_dir():
        raise OutputError(given, f"its parent {parent} is not a directory")
    _probe(parent, given)
    return real


def _probe(directory: Path, given: str) -> None:
    """Refuse ``directory`` if vanet cannot create its staging directory there."""
    try:
        os.rmdir(tempfile.mkdtemp(prefix=".vanet-probe.", dir=directory))
    except OSError as exc:
        raise OutputError(given, f"cannot write in {directory} ({exc.strerror})") from None


# -- staging left by killed runs ---------------------------------------------------------------


def _stale_staging(out: Path) -> list[Path]:
    """The staging directories of runs into ``out`` whose process is gone."""
    stale = []
    for p in out.parent.glob(f".{glob.escape(out.name[:_SHORT])}.*{STAGING}"):
        marker = p / MARKER
        if p.is_symlink() or not marker.is_file():
            continue
        try:
            data = json.loads(marker.read_text())
        except (OSError, ValueError):
            continue
        if data == {"vanet": "staging", "entries": [out.name]} and free(p):
            stale.append(p)
    return stale


# -- writing a run ------------------------------------------------------------------------------


def _not_ours(given: str | Path, clash: list[str]) -> OutputError:
    """The refusal of a run whose entries ``clash`` are in its directory and not vanet's."""
    return OutputError(
        given,
        f"{_listing(clash)} there were not written by vanet; move them or name another directory",
    )


def write_failure(out: str | Path, exc: OSError, kept: str) -> OutputError:
    """The one line for a write that failed in run directory ``out`` (disk full, permissions).

    Args:
        out: The run directory as the user named it.
        exc: The failure.
        kept: What is left, e.g. ``nothing was kept (runs/x is as it was)``.
    """
    where = f" [{Path(exc.filename).name}]" if exc.filename else ""
    reason = exc.strerror or (os.strerror(exc.errno) if exc.errno else str(exc))
    return OutputError(out, f"cannot write the run: {reason}{where}; {kept}")


def _prepared(out: str | Path) -> tuple[Path, list[Path]]:
    """``out`` checked, resolved and created (with its parents); the directories created here."""
    check_out(out, parents=True)
    path = Path(os.path.abspath(out)).resolve()
    made = [p for p in (path, *path.parents) if not p.exists()]
    path.parent.mkdir(parents=True, exist_ok=True)
    try:
        path.mkdir()
    except FileExistsError:
        return path, [p for p in made if p != path]
    return path, made


@contextlib.contextmanager
def run_directory(out: str | Path, cfg: Any = None) -> Iterator[Path]:
    """Yield the staging directory a run writes into; ``out`` holds the run when the block succeeds.

    The block writes into a hidden sibling staging directory, whose entries replace the previous
    run's in ``out`` on success; on an exception (Ctrl-C, SIGTERM and SIGHUP included: see
    :mod:`vanet.app.signals`) it is removed and ``out`` is left as it was. ``out`` is locked for
    the whole block. The resolved config is written to ``config.yaml`` first.

    Args:
        out: The run directory (checked by :func:`check_out`; missing parents are created).
        cfg: The resolved config dataclass, written as ``config.yaml``.

    Raises:
        OutputError: ``out`` is refused by the rule (see the module docstring), another process
            writes there, a write failed (e.g. the disk is full), or entries that vanet did not
            write took the names of the run's files meanwhile (the finished run is then kept in
            the staging directory the message names).
    """
    path, made = _prepared(out)
    with locked(path, out):
        try:
            for stale in _stale_staging(path):
                shutil.rmtree(stale, ignore_errors=True)
            with _staging(path, out) as stage:
                if cfg is not None:
                    (stage / "config.yaml").write_text(dump_yaml(cfg))
                yield stage
                with uninterruptible():  # a signal now would leave half of the run moved
                    _commit(stage, path, out)
        except OSError as exc:
            _remove_if_empty(made)
            raise write_failure(out, exc, f"nothing was kept ({out} is as it was)") from None
        except BaseException:
            _remove_if_empty(made)
            raise


def _remove_if_empty(made: list[Path]) -> None:
    """Remove the directories a failed run created (innermost first), unless someone filled them."""
    for directory in made:
        if directory.is_dir() and not any(directory.iterdir()):
            directory.rmdir()


@contextlib.contextmanager
def _staging(out: Path, given: str | Path) -> Iterator[Path]:
    """A new staging directory for a run into ``out``, locked, removed when the block ends."""
    stage = Path(tempfile.mkdtemp(prefix=f".{out.name[:_SHORT]}.", suffix=STAGING, dir=out.parent))
    try:
        with locked(stage, given):
            _write_marker(stage, [out.name], kind="staging")
            umask = os.umask(0)
            os.umask(umask)
            stage.chmod(0o777 & ~umask)  # as a plain mkdir would make it (mkdtemp: 0o700)
            yield stage
    finally:
        shutil.rmtree(stage, ignore_errors=True)


def _commit(stage: Path, out: Path, given: str | Path) -> None:
    """Move the finished run in ``stage`` into ``out``, replacing only what vanet wrote there."""
    new = _present(stage)
    mine = owned(out) or set()
    present = _present(out)
    clash = sorted(new & (present - mine))
    nested = [n for n in sorted(new & mine) if (out / n / MARKER).is_file()]  # runs in the run
    clash += [n for n in nested if _foreign(out / n)]
    if clash:
        kept = stage.with_name(stage.name[: -len(STAGING)])
        _write_marker(stage, new)  # an ordinary run now, which the next run leaves alone
        os.replace(stage, kept)
        raise OutputError(
            given,
            f"{_listing(clash)} there were not written by vanet; the finished run "
            f"is kept in {kept}",
        )
    _write_marker(out, mine | new)  # listed before they are moved in
    _clear(out, mine)
    for name in sorted(new):
        os.replace(stage / name, out / name)
    with contextlib.suppress(OSError):  # the marker above stays right (it lists a little more)
        _write_marker(out, new | (owned(out) or set()))


class InPlaceRun:
    """A run written in place (:func:`run_in_place`): every entry is listed when it is claimed.

    Attributes:
        path: The run directory, resolved.
        given: The run directory as the user named it (for messages).
    """

    def __init__(self, path: Path, given: str | Path):
        self.path, self.given = path, given

    def claim(self, *names: str) -> Path:
        """List ``names`` as vanet's in the marker, then return the path of the first to write.

        Raises:
            OutputError: One of them is there and vanet did not write it.
        """
        mine = owned(self.path) or set()
        clash = sorted(n for n in names if os.path.lexists(self.path / n) and n not in mine)
        if clash:
            raise _not_ours(self.given, clash)
        if not set(names) <= mine:
            listed = set(_read_marker(self.path) or ())
            _write_marker(self.path, (listed & _present(self.path)) | set(names))
        return self.path / names[0]


@contextlib.contextmanager
def run_in_place(
    out: str | Path, cfg: Any = None, fresh: bool = True, names: Iterable[str] = ()
) -> Iterator[InPlaceRun]:
    """Open ``out`` for a run written in place, locked for the block.

    The marker lists what the run has claimed (:meth:`InPlaceRun.claim`), so a run that is killed
    at any moment owns exactly what it wrote; the user's files, added at any time, stay theirs.

    Args:
        out: The run directory (checked by :func:`check_out`; missing parents are created).
        cfg: The resolved config dataclass, written as ``config.yaml``.
        fresh: Delete the previous run's entries first (False: continue it, as a resumed run does).
        names: The entries the run will write: refused up front if one is there and is not
            vanet's.

    Raises:
        OutputError: ``out`` is refused, another process writes there, or one of ``names`` (or
            ``config.yaml``) is there and vanet did not write it.
    """
    path, _ = _prepared(out)
    with locked(path, out):
        run = InPlaceRun(path, out)
        mine = owned(path) or set()
        wanted = {"config.yaml", *names}
        clash = sorted(n for n in wanted if os.path.lexists(path / n) and n not in mine)
        if clash:
            raise _not_ours(out, clash)
        if fresh:
            _write_marker(path, mine)  # a bare directory becomes a run before anything is deleted
            _clear(path, mine)
        _write_marker(path, (owned(path) or set()))
        if cfg is not None:
            run.claim("config.yaml").write_text(dump_yaml(cfg))
        yield run


__all__ = [
    "MARKER",
    "STAGING",
    "InPlaceRun",
    "check_destination",
    "check_out",
    "default_out",
    "default_root",
    "out_directory",
    "owned",
    "run_directory",
    "run_in_place",
    "shown",
    "write_failure",
    "wrote",
]
