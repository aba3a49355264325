"""Where a config's values come from: its YAML files, included files, overrides, and their paths.

A config file is read strictly (:mod:`vanet.app.strict_yaml`). A section may name another YAML file
instead of a mapping (``arm: arms/planar5.yaml``), relative to the file that names it. A key that
names a file (:class:`PathKey`: ``arm.urdf``, ``generation.network``, ``control.kinematics``) is
resolved relative to the file that gives it, too — the config, or the included file — and an
absolute path is taken as given; a value given by an override (``key=value``) is relative to the
current directory, as anything typed in a shell. :class:`Located` carries that origin from where a value is read to
where the schema resolves it.
"""

from __future__ import annotations

import dataclasses
import os
from collections.abc import Iterable
from pathlib import Path
from typing import Any

import yaml

from vanet.app import strict_yaml
from vanet.errors import ConfigError, OverrideError


class Located(str):
    """A string read from an included file or an override; a relative path in it is from ``base``."""

    base: Path

    def __new__(cls, value: str, base: Path) -> Located:
        """The string ``value``, relative to ``base``."""
        obj = super().__new__(cls, value)
        obj.base = base
        return obj


def located(value: Any, base: Path) -> Any:
    """``value`` (YAML data) with every string in it :class:`Located` at ``base``."""
    if isinstance(value, str):
        return Located(str(value), base)
    if isinstance(value, list):
        return [located(v, base) for v in value]
    if isinstance(value, dict):
        return {k: located(v, base) for k, v in value.items()}
    return value


@dataclasses.dataclass(frozen=True)
class PathKey:
    """A config key whose value names a file.

    Attributes:
        words: Values that are not paths (``exact``).
        bundled: A bare file name (no directory part) not found beside the config names a file
            bundled with vanet (a URDF of ``vanet/assets``), and stays as it is.
    """

    words: tuple[str, ...] = ()
    bundled: bool = False

    def resolve(self, value: str, key: str, base: Path | None) -> str:
        """``value`` relative to the file that gave it (``base``, or the :class:`Located` origin).

        Raises:
            ValueError: A bundled name that is neither beside the config nor bundled.
        """
        base = getattr(value, "base", base)
        value = str(value)
        if value in self.words or base is None or Path(value).is_absolute():
            return value
        beside = Path(os.path.normpath(Path(os.path.abspath(base)) / value))
        if self.bundled and Path(value).name == value and not beside.exists():
            if not (Path(__file__).resolve().parents[1] / "assets" / value).is_file():
                raise ValueError(
                    f"{key}: {value!r} is neither beside the config (in {base}) nor a file "
                    "bundled with vanet"
                )
            return value
        return str(beside)


def read_yaml(path: Path) -> Any:
    """The YAML document at ``path``; ConfigError (one line) if unreadable, not YAML or refused.

    Read strictly (:mod:`vanet.app.strict_yaml`): a key given twice and alias bombs are refused.
    """
    try:
        with open(path, encoding="utf-8") as fh:
            return strict_yaml.load(fh)
    except UnicodeDecodeError:
        raise ConfigError(f"{path}: not a text file (YAML must be UTF-8)") from None
    except strict_yaml.YamlRefused as exc:
        raise ConfigError(f"{path}: {exc}") from None
    except yaml.YAMLError as exc:
        mark = getattr(exc, "problem_mark", None)
        where = f" line {mark.line + 1}" if mark is not None else ""
        raise ConfigError(f"{path}:{where} not valid YAML") from exc
    except OSError as exc:
        raise ConfigError(f"{path}: cannot read ({exc.strerror})") from exc


def included(value: Any, base: Path | None) -> Path | None:
    """The YAML file a section's ``value`` names (relative to its origin), or None."""
    if not (isinstance(value, str) and value.endswith((".yaml", ".yml"))):
        return None
    base = getattr(value, "base", base)
    return None if base is None else (base / value).resolve()


def _inline(node: Any, key: str, base: Path | None) -> Any:
    """Replace an included YAML file name at ``node[key]`` by its mapping, so overrides reach it.

    The strings of the inlined mapping keep the included file as their origin (:class:`Located`).
    """
    path = included(node[key], base)
    if path is not None and path.is_file():
        node[key] = located(read_yaml(path), path.parent)
    return node[key]


def apply_overrides(data: dict, overrides: Iterable[str], base: Path | None = None) -> dict:
    """Apply ``a.b.c=value`` overrides (value parsed as YAML) to a nested mapping, in place.

    Sections given as included files (relative to ``base``) are inlined first. The strings of a
    value are :class:`Located` in the current directory.
    """
    for item in overrides:
        if "=" not in item:
            raise OverrideError(item, "expected key=value")
        path, raw = item.split("=", 1)
        keys = path.strip().split(".")
        if not all(keys):
            raise OverrideError(item, "expected key=value with a key such as a.b")
        node = data
        for k in keys[:-1]:
            if isinstance(node, list) and k.isdigit() and int(k) < len(node):
                node = node[int(k)]
            elif (
                isinstance(node, dict)
                and k in node
                and isinstance(_inline(node, k, base), (dict, list))
            ):
                node = node[k]
            elif isinstance(node, dict) and k not in node:
                node = node.setdefault(k, {})
            else:
                raise OverrideError(item, f"{k!r} is not a section")
        last = keys[-1]
        try:
            value = located(strict_yaml.load(raw), Path.cwd())
        except strict_yaml.YamlRefused as exc:
            raise OverrideError(item, f"the value is refused: {exc}") from None
        except yaml.YAMLError:
            raise OverrideError(item, f"the value {raw!r} is not valid YAML") from None
        if isinstance(node, list):
            if not (last.isdigit() and int(last) < len(node)):
                raise OverrideError(item, f"{last!r} is not an index of the list")
            node[int(last)] = value
        else:
            node[last] = value
    return data


__all__ = ["Located", "PathKey", "apply_overrides", "included", "located", "read_yaml"]
