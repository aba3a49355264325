"""``vanet info``'s reading of a config: which command's schema a file is written for."""

from __future__ import annotations

from pathlib import Path

from vanet.app.config import SceneConfig
from vanet.app.config_sources import read_yaml
from vanet.app.recipes import control_recipe as control
from vanet.app.recipes import generate_recipe as generate
from vanet.app.recipes import train_recipe as train
from vanet.arms.virtual import VirtualArmSet
from vanet.errors import ConfigError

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


def virtual_arm_set(cfg: SceneConfig) -> VirtualArmSet:
    """The config's virtual-arm set; a generation run's counts the coordinates its planners weight.

    A coordinate of zero weight in W^k (7) is not controlled (:meth:`VirtualArmSet.from_weights`):
    e.g. the elbow's position beside a pose end-effector is 3 + 6 task coordinates, not 6 + 6.
    """
    if isinstance(cfg, generate.GenerateConfig):
        return generate.virtual_arm_set(cfg)
    return cfg.virtual_arm_set()
