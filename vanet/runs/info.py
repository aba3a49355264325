"""``vanet info``'s reading of a config: which command's schema a file is written for."""

from __future__ import annotations

from pathlib import Path

from vanet.config import SceneConfig, read_yaml
from vanet.errors import ConfigError
from vanet.runs import control, generate, train

#: The schema of each command's configs, by the section that marks them.
SCHEMAS: dict[str, type[SceneConfig]] = {
    module.SECTION: module.SCHEMA for module in (train, generate, control)
}


def schema_for(path: str | Path) -> type[SceneConfig]:
    """The schema of the command whose section the config has (SceneConfig if none)."""
    try:
        data = read_yaml(Path(path)) or {}
    except ConfigError:
        return SceneConfig  # load_config reports the problem with the file
    for section, schema in SCHEMAS.items():
        if isinstance(data, dict) and section in data:
            return schema
    return SceneConfig
