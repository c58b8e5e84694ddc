"""The ``link:`` section of ``configs/*.yaml`` (schema in :mod:`mavdq.config.link_schema`).

``load_link_settings`` reads only the ``link:`` section, so it works on a controller
config file whatever else that file holds.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

from pydantic import BaseModel, ConfigDict, ValidationError

from mavdq.config.link_schema import (
    ArduPilotSettings,
    CommandSettings,
    LinkSettings,
    ParamSettings,
    Px4Settings,
    StreamSettings,
)
from mavdq.config.loader import format_validation_error, read_yaml_mapping
from mavdq.errors import ConfigError

__all__ = [
    "ArduPilotSettings",
    "CommandSettings",
    "LinkSettings",
    "ParamSettings",
    "Px4Settings",
    "StreamSettings",
    "load_link_settings",
    "parse_link_settings",
]


class _LinkSection(BaseModel):
    """A config file seen only through its ``link:`` key (other keys belong to others)."""

    model_config = ConfigDict(extra="ignore", strict=True, frozen=True)
    link: LinkSettings


def parse_link_settings(data: dict[str, Any], source: str | Path) -> LinkSettings:
    """Validate a mapping holding a ``link:`` key; ``source`` names it in the error."""
    try:
        return _LinkSection.model_validate(data).link
    except ValidationError as exc:
        raise ConfigError(format_validation_error(source, exc, _LinkSection)) from None


def load_link_settings(path: str | Path) -> LinkSettings:
    """The ``link:`` section of a YAML file, or a one-line :class:`ConfigError`."""
    return parse_link_settings(read_yaml_mapping(path), path)
