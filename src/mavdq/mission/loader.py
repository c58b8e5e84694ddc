"""Load ``missions/*.yaml``: validated, one line per mistake, config path resolved."""

from __future__ import annotations

from pathlib import Path

from pydantic import ValidationError

from mavdq.config.loader import format_validation_error, read_yaml_mapping, resolve_path
from mavdq.errors import ConfigError
from mavdq.mission.schema import Mission


def load_mission(path: str | Path) -> Mission:
    data = read_yaml_mapping(path)
    try:
        return Mission.model_validate(data)
    except ValidationError as exc:
        raise ConfigError(format_validation_error(path, exc, Mission)) from None


def mission_config_path(mission_path: str | Path, mission: Mission) -> Path:
    """The controller config a mission names, relative to the mission file; a shipped
    config when that is not there, so a mission copied out of ``missions/`` still finds
    its ``../configs/x650.yaml``."""
    return resolve_path(mission.config, "configs", beside=Path(mission_path).parent)
