"""Run directories, trajectory files and their JSON sidecars.

The rule for ``--out`` (and the default ``runs/<name>/``): **a run never deletes, moves or
overwrites anything vanet did not write.** A run directory carries a marker, ``.vanet-run``, that
lists the entries vanet wrote there. The run directory may be

- a path that does not exist yet, in an existing, writable directory (only the default
  ``runs/`` is created when missing);
- an empty directory;
- a previous vanet run (the marker is there): the entries that run wrote are replaced, anything
  else in it (your notes) is left alone.

Everything else is refused before any computation, with one line naming ``--out`` and the reason
(:class:`~vanet.errors.OutputError`): a file, a directory that is not empty and not a vanet run,
the current directory or one above it, a path under ``/proc``, ``/sys`` or ``/dev``, a missing,
read-only or non-directory parent.

A run writes into a hidden staging sibling (``.<name>.XXXX``) and moves its entries into place only
when it succeeds, so an error never leaves a half-written run behind. Training writes into its run
directory in place (``keep``), so that an interrupted run can be resumed from its checkpoint.
"""

from __future__ import annotations

import contextlib
import dataclasses
import json
import os
import shutil
import tempfile
from collections.abc import Iterable, Iterator, Mapping
from pathlib import Path
from typing import Any

import numpy as np
import yaml

from vanet.errors import OutputError


def to_dict(cfg: Any) -> Any:
    """The resolved config as plain YAML-able data (includes inlined)."""
    if dataclasses.is_dataclass(cfg) and not isinstance(cfg, type):
        return {f.name: to_dict(getattr(cfg, f.name)) for f in dataclasses.fields(cfg)}
    if isinstance(cfg, (list, tuple)):
        return [to_dict(v) for v in cfg]
    if isinstance(cfg, dict):
        return {k: to_dict(v) for k, v in cfg.items()}
    return cfg


def dump_yaml(cfg: Any) -> str:
    """The resolved config as YAML text."""
    return yaml.safe_dump(to_dict(cfg), sort_keys=False)


#: The marker of a vanet run directory: JSON with the entries vanet wrote there.
MARKER = ".vanet-run"
#: Kernel filesystems: nothing is written there.
_KERNEL = (Path("/proc"), Path("/sys"), Path("/dev"))


def default_out(name: str) -> Path:
    """``runs/<name>/`` under the current directory."""
    return Path("runs") / name


def out_directory(given: str | None, name: str) -> Path:
    """The run directory of a command: ``--out`` (``given``) or ``runs/<name>/``, checked up front.

    Raises:
        OutputError: The rule of this module refuses it (see :func:`check_out`).
    """
    out = Path(given) if given is not None else default_out(name)
    check_out(out, parents=given is None)
    return out


def _read_marker(path: Path) -> dict | None:
    """The marker of directory ``path`` (None without one); refuse an unreadable marker."""
    marker = path / MARKER
    if not marker.is_file():
        return None
    try:
        data = json.loads(marker.read_text())
        lists = [data["entries"], data.get("foreign") or []]
        if not all(isinstance(x, list) and all(isinstance(e, str) for e in x) for x in lists):
            raise TypeError
    except (OSError, ValueError, KeyError, TypeError):
        raise OutputError(f"--out {path}: its {MARKER} is unreadable; remove it by hand") from None
    return data


def _write_marker(path: Path, entries: Iterable[str], foreign: Iterable[str] | None = None) -> None:
    data: dict[str, Any] = {"vanet": "run directory", "entries": sorted(entries)}
    if foreign is not None:  # an open run: anything not foreign appeared since and is vanet's
        data["foreign"] = sorted(foreign)
    (path / MARKER).write_text(json.dumps(data, indent=1) + "\n")


def _present(path: Path) -> set[str]:
    return {p.name for p in path.iterdir()} - {MARKER}


def owned(path: Path) -> set[str] | None:
    """The entries of directory ``path`` that vanet wrote (None: not a vanet run directory)."""
    marker = _read_marker(path)
    if marker is None:
        return None
    present = _present(path)
    if marker.get("foreign") is not None:  # opened in place and not sealed (e.g. killed)
        return present - set(marker["foreign"])
    return present & set(marker["entries"])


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
    for name in names:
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


def check_out(out: str | Path, parents: bool = False) -> None:
    """Refuse ``out`` as a run directory, up front and with one line, where the rule forbids it.

    Args:
        out: The run directory (``--out``, or the default ``runs/<name>/``).
        parents: Create missing parents (the default ``runs/``); an explicit ``--out`` needs an
            existing parent.

    Raises:
        OutputError: ``out`` is not a place for a run (see the module docstring).
    """
    real = check_destination(out, parents)
    if real.is_dir():
        present = _present(real)
        if owned(real) is None and present:
            raise OutputError(
                f"--out {out}: directory is not empty and not a vanet run (holds "
                f"{_listing(sorted(present))}); name a new or empty directory"
            )


def check_destination(out: str | Path, parents: bool = False) -> Path:
    """Refuse ``out`` as a directory to write into, whatever it holds.

    Refused: a file, a path under a kernel filesystem, the current directory or one above it, a
    missing (unless ``parents``), read-only or non-directory parent.

    Returns:
        ``out`` resolved through symbolic links.

    Raises:
        OutputError: One line naming ``--out`` and the reason.
    """
    given = str(out)
    if not given:
        raise OutputError("--out: empty path")
    path = Path(os.path.abspath(out))
    real = path.resolve()
    for kernel in _KERNEL:
        if real == kernel or kernel in real.parents:
            raise OutputError(f"--out {given}: under {kernel}, a kernel filesystem, not for files")
    cwd = Path.cwd().resolve()
    if real == cwd or real in cwd.parents:
        raise OutputError(
            f"--out {given}: is the current directory or contains it; name a new directory"
        )
    if path.is_symlink() and not real.exists():
        raise OutputError(f"--out {given}: is a symbolic link to nothing ({os.readlink(path)})")
    if real.exists():
        if not real.is_dir():
            raise OutputError(
                f"--out {given}: is a file, not a directory (vanet overwrites only what it wrote)"
            )
        _probe(real, given)
        _probe(real.parent, given)
        return real
    parent = real.parent
    if not parent.exists() and parents:
        while not parent.exists():
            parent = parent.parent
    elif not parent.exists():
        raise OutputError(f"--out {given}: its parent {parent} does not exist (create it first)")
    if not parent.is_dir():
        raise OutputError(f"--out {given}: its parent {parent} is not a directory")
    _probe(parent, given)
    return real


def _probe(directory: Path, given: str) -> None:
    """Refuse ``directory`` if vanet cannot create its staging directory there."""
    try:
        os.rmdir(tempfile.mkdtemp(prefix=".vanet-probe.", dir=directory))
    except OSError as exc:
        raise OutputError(f"--out {given}: cannot write in {directory} ({exc.strerror})") from None


@contextlib.contextmanager
def run_directory(
    out: str | Path, cfg: Any = None, keep: bool = False, fresh: bool = True
) -> Iterator[Path]:
    """Yield the directory a run writes into; ``out`` holds the run when the block succeeds.

    Staged (the default): the block writes into a hidden sibling staging directory, whose entries
    replace the previous run's in ``out`` on success; on an exception it is removed and ``out`` is
    left as it was. In place (``keep``): the block writes into ``out`` itself (training, so that a
    checkpoint outlives an interruption), opened by :func:`open_run`. Either way only what vanet
    wrote is deleted or replaced, and the resolved config is written to ``config.yaml`` first.

    Args:
        out: The run directory (checked by :func:`check_out`; missing parents are created).
        cfg: The resolved config dataclass, written as ``config.yaml``.
        keep: Write into ``out`` in place instead of staging.
        fresh: With ``keep``: delete the previous run's entries first (False: continue it).

    Raises:
        OutputError: ``out`` is refused by the rule (see the module docstring), or entries that
            vanet did not write took the names of the run's files meanwhile (the finished run is
            then kept in the staging directory the message names).
    """
    if keep:
        out = open_run(out, fresh)
        try:
            if cfg is not None:
                (out / "config.yaml").write_text(dump_yaml(cfg))
            yield out
        finally:
            seal_run(out)
        return
    out = _prepared(out)
    stage = Path(tempfile.mkdtemp(prefix=f".{out.name}.", dir=out.parent))
    umask = os.umask(0)
    os.umask(umask)
    stage.chmod(0o777 & ~umask)  # as a plain mkdir would make it (mkdtemp: 0o700)
    try:
        if cfg is not None:
            (stage / "config.yaml").write_text(dump_yaml(cfg))
        yield stage
    except BaseException:
        shutil.rmtree(stage, ignore_errors=True)
        raise
    _commit(stage, out)


def _prepared(out: str | Path) -> Path:
    """``out`` checked, resolved (through symbolic links), with its parents created."""
    check_out(out, parents=True)
    path = Path(os.path.abspath(out)).resolve()
    path.parent.mkdir(parents=True, exist_ok=True)
    return path


def open_run(out: str | Path, fresh: bool = True) -> Path:
    """Open ``out`` for a run written in place; :func:`seal_run` closes it.

    The marker lists what was in ``out`` before (not vanet's); whatever appears afterwards is the
    run's, also when the run is killed before it is sealed.

    Args:
        out: The run directory (checked by :func:`check_out`; missing parents are created).
        fresh: Delete the previous run's entries first (False: continue it, ``--resume``).

    Returns:
        The resolved run directory.
    """
    path = _prepared(out)
    path.mkdir(exist_ok=True)
    mine = owned(path) or set()
    if fresh:
        _clear(path, mine)
    _write_marker(path, (), foreign=_present(path) - mine)
    return path


def seal_run(out: str | Path) -> None:
    """Close a run opened by :func:`open_run`: its marker lists every entry it wrote."""
    path = Path(out)
    _write_marker(path, owned(path) or ())


def _commit(stage: Path, out: Path) -> None:
    """Move the finished run in ``stage`` into ``out``, replacing only what vanet wrote there."""
    new = _present(stage)
    _write_marker(stage, new)
    if not out.exists():
        os.replace(stage, out)
        return
    mine = owned(out)
    present = _present(out)
    if mine is None and present:
        raise OutputError(
            f"--out {out}: is not a vanet run any more (holds {_listing(sorted(present))}); "
            f"the finished run is kept in {stage}"
        )
    mine = mine or set()
    clash = sorted(new & (present - mine))
    nested = [n for n in sorted(new & mine) if (out / n / MARKER).is_file()]  # runs in the run
    clash += [n for n in nested if _foreign(out / n)]
    if clash:
        raise OutputError(
            f"--out {out}: {_listing(clash)} there were not written by vanet; the finished run "
            f"is kept in {stage}"
        )
    if owned(out) is not None and not _foreign(out):  # all vanet's: swap the whole directory
        trash = Path(tempfile.mkdtemp(prefix=f".{out.name}.old.", dir=out.parent))
        os.replace(out, trash / "run")
        os.replace(stage, out)
        shutil.rmtree(trash, ignore_errors=True)
        return
    _clear(out, mine)
    for name in new:
        os.replace(stage / name, out / name)
    _write_marker(out, new | (mine & _present(out)))
    shutil.rmtree(stage, ignore_errors=True)


def save_npz(path: str | Path, arrays: Mapping[str, Any], meta: Any = None) -> None:
    """Write ``arrays`` (tensors or arrays) to ``path`` (.npz) and ``meta`` to a ``.json`` sidecar.

    ``meta`` is a mapping or a config dataclass (written as :func:`to_dict` gives it).
    """
    path = Path(path)
    data: dict[str, Any] = {
        k: (v.detach().cpu().numpy() if hasattr(v, "detach") else np.asarray(v))
        for k, v in arrays.items()
    }
    np.savez(path, **data)
    if meta is not None:
        path.with_suffix(".json").write_text(json.dumps(to_dict(meta), indent=2, default=str))
