"""Trajectory files and their JSON sidecars, and configs as plain data.

Run directories (where a command writes, what vanet owns there) are the application's concern:
:mod:`vanet.app.run_directory`.
"""

from __future__ import annotations

import dataclasses
import json
from collections.abc import Mapping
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
