"""Schema and loader of ``configs/mock-autopilot.yaml``: the autopilot's own tunables.

The airframe lives in the plant's ``configs/mock-x650.yaml``; this file is what makes the
mock behave like PX4 or ArduPilot: boot timing, default streams, parameter table
and the outer loops the mock flies by itself.
"""

from __future__ import annotations

from pathlib import Path
from typing import Annotated, Literal

from pydantic import Field, ValidationError, field_validator

from mavdq.config.loader import format_validation_error, read_yaml_mapping
from mavdq.config.loader import resolve_path as resolve_config_path  # the one resolver
from mavdq.config.strict import LAX_TYPES, NonNegativeFloat, PositiveFloat, StrictModel
from mavdq.errors import ConfigError

Flavour = Literal["px4", "ardupilot"]
FLAVOURS: tuple[Flavour, ...] = ("px4", "ardupilot")
DEFAULT_CONFIG_PATH = Path("configs/mock-autopilot.yaml")

# Their value comes from the airframe (plant.reported_hover_thrust), not from this file.
HOVER_THRUST_PARAMS = ("MPC_THR_HOVER", "MOT_THST_HOVER")

ParamType = Literal["INT8", "UINT8", "INT16", "UINT16", "INT32", "UINT32", "REAL32"]


class _Schema(StrictModel):
    model_config = LAX_TYPES  # as the plant's file (mavdq.sim.physics.params) reads its YAML


class HomeConfig(_Schema):
    """Geodetic origin of LOCAL_POSITION_NED (HOME_POSITION, GLOBAL_POSITION_INT)."""

    latitude_deg: Annotated[float, Field(ge=-90.0, le=90.0)]
    longitude_deg: Annotated[float, Field(ge=-180.0, le=180.0)]
    altitude_m: float


class GuidanceConfig(_Schema):
    """Gains of the loops the mock flies itself (hold, land, take-off, climb rate)."""

    position_p: PositiveFloat
    velocity_p: PositiveFloat
    velocity_z_p: PositiveFloat
    velocity_z_i: NonNegativeFloat
    max_speed_xy: PositiveFloat
    max_accel_xy: PositiveFloat
    max_tilt_deg: Annotated[float, Field(gt=0.0, lt=80.0)]
    yaw_p: PositiveFloat


class CommonConfig(_Schema):
    control_rate_hz: Annotated[float, Field(ge=10.0, le=1000.0)]
    home: HomeConfig
    guidance: GuidanceConfig
    landed_disarm_hysteresis_s: NonNegativeFloat


class ParamDefault(_Schema):
    """One parameter: its MAVLink type and default value.

    ``value: null`` is allowed only for the hover-thrust parameters, whose value the
    airframe file owns (``plant.reported_hover_thrust`` in configs/mock-x650.yaml).
    """

    type: ParamType
    value: float | None


class VersionConfig(_Schema):
    major: Annotated[int, Field(ge=0, le=255)]
    minor: Annotated[int, Field(ge=0, le=255)]
    patch: Annotated[int, Field(ge=0, le=255)]


class FlavourConfig(_Schema):
    """What differs between the PX4 and the ArduPilot face."""

    estimator_ready_s: NonNegativeFloat
    arming_delay_s: NonNegativeFloat = Field(
        description="after arming the motors give no thrust this long (ArduCopter's "
        "ARMING_DELAY_SEC); then, on the ground, they spool up first (MOT_SPOOL_TIME)"
    )
    reboot_s: NonNegativeFloat = Field(
        description="after a reboot the autopilot is silent this long, then boots afresh"
    )
    version: VersionConfig
    streams_hz: dict[str, NonNegativeFloat]
    params: dict[str, ParamDefault]
    set_mode_acks: Annotated[int, Field(ge=1, le=3)] = 1
    rc_present: bool = Field(
        default=False,
        description="an RC receiver (manual control) is connected and valid; SITL has none",
    )

    @field_validator("params")
    @classmethod
    def _names_fit_mavlink(cls, value: dict[str, ParamDefault]) -> dict[str, ParamDefault]:
        for name, spec in value.items():
            if not name or len(name) > 16 or not name.isascii():
                raise ValueError(f"parameter names are 1..16 ASCII characters ({name!r})")
            if spec.value is None and name not in HOVER_THRUST_PARAMS:
                raise ValueError(
                    f"{name}: a value is required (null only for {', '.join(HOVER_THRUST_PARAMS)})"
                )
        return value

    @field_validator("streams_hz")
    @classmethod
    def _heartbeat_streams(cls, value: dict[str, float]) -> dict[str, float]:
        if value.get("HEARTBEAT", 0.0) <= 0.0:
            raise ValueError("HEARTBEAT must stream (every MAVLink autopilot sends it at 1 Hz)")
        return value


class AutopilotConfig(_Schema):
    """The whole of ``configs/mock-autopilot.yaml``."""

    common: CommonConfig
    px4: FlavourConfig
    ardupilot: FlavourConfig

    def flavour(self, name: Flavour) -> FlavourConfig:
        return self.px4 if name == "px4" else self.ardupilot


def load_autopilot_config(path: str | Path = DEFAULT_CONFIG_PATH) -> AutopilotConfig:
    """Parse and validate the mock autopilot's YAML; errors are one line (ConfigError)."""
    path = resolve_config_path(path)
    data = read_yaml_mapping(path)
    try:
        config = AutopilotConfig.model_validate(data)
    except ValidationError as exc:
        raise ConfigError(format_validation_error(path, exc, AutopilotConfig)) from None
    from mavdq.sim.autopilot.streams import known_stream_names

    for flavour in FLAVOURS:
        for name in config.flavour(flavour).streams_hz:
            if name not in known_stream_names():
                allowed = ", ".join(sorted(known_stream_names()))
                raise ConfigError(
                    f"{path}: {flavour}.streams_hz.{name}: unknown stream; "
                    f"expected one of: {allowed}"
                )
    return config
