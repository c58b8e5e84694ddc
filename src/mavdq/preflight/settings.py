"""configs/preflight.yaml: what preflight adds to the controller config."""

from __future__ import annotations

from pathlib import Path
from typing import Annotated

from pydantic import BaseModel, ConfigDict, Field, ValidationError

from mavdq.config.loader import format_validation_error, read_yaml_mapping, resolve_path
from mavdq.errors import ConfigError

DEFAULT_SETTINGS_PATH = Path("configs/preflight.yaml")


class PreflightSettings(BaseModel):
    """What preflight adds to the controller config; every number in configs/preflight.yaml."""

    model_config = ConfigDict(extra="forbid", strict=True, frozen=True)

    measure_s: Annotated[float, Field(gt=0.0, description="rate measurement window, s")]
    min_rate_fraction: Annotated[
        float, Field(gt=0.0, le=1.0, description="no-go below this fraction of the asked rate")
    ]
    estimator_wait_s: Annotated[
        float, Field(ge=0.0, description="wait this long for estimator and pre-arm, s")
    ]
    poll_period_s: Annotated[float, Field(gt=0.0, description="ask SYS_STATUS this often, s")]
    reply_timeout_s: Annotated[
        float,
        Field(
            gt=0.0,
            description="wait this long for a message asked for (AUTOPILOT_VERSION, SYS_STATUS, "
            "the estimator flags), asking again every link.command.timeout_s, s",
        ),
    ]
    serial_max_utilisation: Annotated[
        float, Field(gt=0.0, le=1.0, description="fraction of baud/10 a serial link may carry")
    ]
    serial_full_duplex: bool = Field(
        description="true: wired UART (directions separate); false: radio (shared air time)"
    )


class _SettingsFile(BaseModel):
    model_config = ConfigDict(extra="forbid", strict=True, frozen=True)
    preflight: PreflightSettings


def load_preflight_settings(path: str | Path = DEFAULT_SETTINGS_PATH) -> PreflightSettings:
    """configs/preflight.yaml validated, or a one-line :class:`ConfigError`."""
    path = resolve_path(path)
    try:
        return _SettingsFile.model_validate(read_yaml_mapping(path)).preflight
    except ValidationError as exc:
        raise ConfigError(format_validation_error(path, exc, _SettingsFile)) from None
