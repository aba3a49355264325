"""Run directories, trajectory files and their JSON sidecars.

A run writes into a temporary sibling directory and renames it into place only when it succeeds, so
that an error never leaves a half-written ``runs/<name>/`` behind.
"""

from __future__ import annotations

import contextlib
import dataclasses
import json
import os
import shutil
import tempfile
from collections.abc import Iterator, Mapping
from pathlib import Path
from typing import Any

import numpy as np
import yaml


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


def default_out(name: str) -> Path:
    """``runs/<name>/`` under the current directory."""
    return Path("runs") / name


@contextlib.contextmanager
def run_directory(out: str | Path, cfg: Any = None, keep: bool = False) -> Iterator[Path]:
    """Yield a staging directory that becomes ``out`` when the block finishes without error.

    The resolved config is written to ``config.yaml`` in it first. On an exception the staging
    directory is removed and ``out`` is left as it was. An existing ``out`` is replaced on success
    (or, with ``keep``, written into directly: used by ``--resume``).

    Args:
        out: The run directory.
        cfg: The resolved config dataclass, written as ``config.yaml``.
        keep: Write into an existing ``out`` in place instead of staging.
    """
    out = Path(out)
    if keep and out.is_dir():
        if cfg is not None:
            (out / "config.yaml").write_text(dump_yaml(cfg))
        yield out
        return
    out.parent.mkdir(parents=True, exist_ok=True)
    stage = Path(tempfile.mkdtemp(prefix=f".{out.name}.", dir=out.parent))
    try:
        if cfg is not None:
            (stage / "config.yaml").write_text(dump_yaml(cfg))
        yield stage
    except BaseException:
        shutil.rmtree(stage, ignore_errors=True)
        raise
    if out.exists():
        old = out.with_name(f".{out.name}.old")
        shutil.rmtree(old, ignore_errors=True)
        os.replace(out, old)
        os.replace(stage, out)
        shutil.rmtree(old, ignore_errors=True)
    else:
        os.replace(stage, out)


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
