"""Schema of the ``link:`` section of ``configs/*.yaml``: every timeout and retry count of
the link layer.

Nothing here has a default but mavdq's own MAVLink id: a config names each number, so
what a flight used is on record. The id came later, and a config written before it keeps
loading as MAVLink's ground station, 255/190, which is what mavdq always was.

It lives in :mod:`mavdq.config` so the controller config can validate it as one of its
sections; :mod:`mavdq.link.settings` re-exports it.
"""

from __future__ import annotations

from typing import Annotated, Literal

from pydantic import Field, model_validator

from mavdq.config.strict import NonNegativeFloat, PositiveFloat, StrictModel

Retries = Annotated[int, Field(ge=0, le=20)]
MavlinkId = Annotated[int, Field(ge=1, le=255)]
GCS_SYSTEM_ID = 255
"""a ground station's system id (QGroundControl, MAVProxy; ArduPilot's default SYSID_MYGCS)"""
GCS_COMPONENT_ID = 190
"""MAV_COMP_ID_MISSIONPLANNER, as QGroundControl and MAVProxy use"""
Share = Annotated[float, Field(gt=0.0, lt=1.0)]


class CommandSettings(StrictModel):
    timeout_s: PositiveFloat = Field(
        description="wait this long for a COMMAND_ACK before resending; also how often a "
        "MAV_CMD_REQUEST_MESSAGE is resent until its message arrives"
    )
    retries: Retries = Field(description="resends after the first attempt")
    in_progress_timeout_s: PositiveFloat = Field(
        description="after MAV_RESULT_IN_PROGRESS, wait this long for the final result"
    )


class ParamSettings(StrictModel):
    timeout_s: PositiveFloat = Field(
        description="wait this long for a PARAM_VALUE before asking again"
    )
    retries: Retries = Field(description="re-requests after the first attempt")


class Px4Settings(StrictModel):
    offboard_loss_timeout_min_s: PositiveFloat = Field(
        description="COM_OF_LOSS_T below this is refused (a late setpoint would fail over)"
    )
    offboard_loss_timeout_max_s: PositiveFloat = Field(
        description="COM_OF_LOSS_T above this is refused (a dead link would go unnoticed)"
    )

    @model_validator(mode="after")
    def _timeout_range(self) -> Px4Settings:
        low, high = self.offboard_loss_timeout_min_s, self.offboard_loss_timeout_max_s
        _ordered(low, high, "offboard_loss")
        return self


class ArduPilotSettings(StrictModel):
    guided_mode: Literal["GUIDED", "GUIDED_NOGPS"] = Field(
        description="Copter mode that takes SET_ATTITUDE_TARGET"
    )
    guided_timeout_min_s: PositiveFloat = Field(
        description="GUID_TIMEOUT below this is refused (a late setpoint would level the vehicle)"
    )
    guided_timeout_max_s: PositiveFloat = Field(
        description="GUID_TIMEOUT above this is refused (the last body rates would fly on "
        "that long after mavdq stopped)"
    )
    arming_delay_s: NonNegativeFloat = Field(
        description="after arming, wait this long before the mission: the motors give no "
        "thrust meanwhile (ArduCopter ARMING_DELAY_SEC)"
    )

    @model_validator(mode="after")
    def _timeout_range(self) -> ArduPilotSettings:
        _ordered(self.guided_timeout_min_s, self.guided_timeout_max_s, "guided")
        return self


def _ordered(low: float, high: float, name: str) -> None:
    """A parameter's accepted range must hold a value, or its fix would flip between two
    values that both fail."""
    if not low <= high:
        raise ValueError(
            f"{name}_timeout_min_s {low:g} must not be above {name}_timeout_max_s {high:g}"
        )


class StreamSettings(StrictModel):
    """In flight: the control streams kept at the rate mavdq asked for. Another ground
    station on the link may lower them (autopilots keep one rate per message per link)."""

    reassert_period_s: PositiveFloat = Field(
        description="ask for ATTITUDE and LOCAL_POSITION_NED at the loop rate again at most "
        "this often, and measure their rates over this window"
    )
    low_rate_fraction: Share = Field(
        description="a stream below this fraction of the loop rate over reassert_period_s, "
        "even counting every packet the link lost as one of its, is asked for again"
    )
    silence_share: Share = Field(
        description="a stream silent for this share of failsafe.telemetry_timeout_s while "
        "the autopilot's other packets arrive without a gap in their sequence numbers is "
        "asked for again: early enough to arrive before the stale-telemetry failsafe"
    )
    max_fruitless_reasserts: Annotated[int, Field(ge=1)] = Field(
        description="after this many re-asserts in a row with no full period of healthy "
        "rates after them, stop asking and say so once: an autopilot or a link that cannot "
        "send the rate is not helped by commands every period"
    )


class LinkSettings(StrictModel):
    system_id: MavlinkId = Field(
        default=GCS_SYSTEM_ID,
        description="mavdq's own MAVLink system id: what ArduPilot's SYSID_MYGCS "
        "(MAV_GCS_SYSID from 4.7) names when SYSID_ENFORCE takes packets from it alone",
    )
    component_id: MavlinkId = Field(
        default=GCS_COMPONENT_ID,
        description="mavdq's own MAVLink component id; with system_id, what another member "
        "of the link must not send as",
    )
    heartbeat_period_s: PositiveFloat = Field(description="GCS HEARTBEAT period (MAVLink: 1 Hz)")
    connect_timeout_s: PositiveFloat = Field(description="TCP connect timeout")
    target_timeout_s: PositiveFloat = Field(description="wait this long for an autopilot HEARTBEAT")
    mode_change_timeout_s: PositiveFloat = Field(
        description="wait this long for HEARTBEAT to show a commanded mode or arming state"
    )
    setpoint_stream_timeout_s: PositiveFloat = Field(
        description="PX4: wait this long for the setpoint stream before asking for OFFBOARD"
    )
    tlog_flush_period_s: PositiveFloat = Field(description="the .tlog buffer is written this often")
    command: CommandSettings
    params: ParamSettings
    px4: Px4Settings
    ardupilot: ArduPilotSettings
    streams: StreamSettings

    def source_ids(self, system: int | None, component: int | None) -> tuple[int, int]:
        """mavdq's own (system, component): ``--source-system``/``--source-component``
        where given, else ``system_id``/``component_id``."""
        return (
            self.system_id if system is None else system,
            self.component_id if component is None else component,
        )
