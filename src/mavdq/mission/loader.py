"""Load ``missions/*.yaml``: validated, one line per mistake, config path resolved."""

from __future__ import annotations

from pathlib import Path

from pydantic import ValidationError

from mavdq.config.loader import format_validation_error, read_yaml_mapping, resolve_path
from mavdq.errors import ConfigError
from mavdq.mission.compile import compile_mission
from mavdq.mission.schema import Mission


def load_mission(path: str | Path) -> Mission:
    """The mission in ``path``, refused (one line) where a field is wrong or its phases do
    not fit together (compiled once here, so a flight never finds out after preflight)."""
    data = read_yaml_mapping(path)
    try:
        mission = Mission.model_validate(data)
    except ValidationError as exc:
        raise ConfigError(format_validation_error(path, exc, Mission)) from None
    try:
        compile_mission(mission)
    except ConfigError as exc:
        raise ConfigError(f"{path}: {exc}") from None
    return mission


def mission_config_path(mission_path: str | Path, mission: Mission) -> Path:
    """The controller config a mission names, relative to the mission file; a shipped
    config when that is not there, so a mission copied out of ``missions/`` still finds
    its ``../configs/x650.yaml``."""
    return resolve_path(mission.config, "configs", beside=Path(mission_path).parent)
