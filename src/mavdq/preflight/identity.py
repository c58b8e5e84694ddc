"""Which autopilot and firmware: HEARTBEAT, then AUTOPILOT_VERSION on request."""

from __future__ import annotations

import asyncio
import contextlib
import math
from dataclasses import dataclass

from mavdq.link.codec import mavlink
from mavdq.link.endpoint import MavlinkEndpoint
from mavdq.link.errors import CommandRejected, LinkError
from mavdq.link.params import ParamClient
from mavdq.link.profiles import AutopilotProfile
from mavdq.link.requests import Asked, request_message
from mavdq.preflight.common import ask_for, enum_name
from mavdq.preflight.firmware import decode_flight_sw_version
from mavdq.preflight.results import CheckResult
from mavdq.preflight.settings import PreflightSettings

# ArduCopter takes body rates in SET_ATTITUDE_TARGET with attitude ignored only from
# 4.2 on (DESIGN §7; ArduCopter/GCS_Mavlink.cpp handle_message_set_attitude_target).
ARDUPILOT_MIN_VERSION = (4, 2, 0)

_MULTIROTORS = frozenset(
    {
        mavlink.MAV_TYPE_QUADROTOR,
        mavlink.MAV_TYPE_HEXAROTOR,
        mavlink.MAV_TYPE_OCTOROTOR,
        mavlink.MAV_TYPE_TRICOPTER,
        mavlink.MAV_TYPE_DECAROTOR,
        mavlink.MAV_TYPE_DODECAROTOR,
        mavlink.MAV_TYPE_COAXIAL,
    }
)


async def request_autopilot_version(
    endpoint: MavlinkEndpoint, profile: AutopilotProfile, settings: PreflightSettings
) -> Asked:
    """AUTOPILOT_VERSION via MAV_CMD_REQUEST_MESSAGE, asked again until it comes or
    ``reply_timeout_s`` passes; if the autopilot refuses that command, the rest of the time
    goes to the older MAV_CMD_REQUEST_AUTOPILOT_CAPABILITIES (param1 = 1, common.xml)."""
    loop = asyncio.get_running_loop()
    deadline = loop.time() + settings.reply_timeout_s
    try:
        return await ask_for(endpoint, profile, settings, "AUTOPILOT_VERSION")
    except CommandRejected:
        pass
    with contextlib.suppress(CommandRejected):
        return await request_message(
            endpoint,
            "AUTOPILOT_VERSION",
            resend_s=profile.settings.command.timeout_s,
            timeout_s=max(deadline - loop.time(), 0.0),
            command=mavlink.MAV_CMD_REQUEST_AUTOPILOT_CAPABILITIES,
            params=(1.0,),
        )
    return Asked(None, 2, settings.reply_timeout_s)  # both commands refused


async def check_identity(
    endpoint: MavlinkEndpoint, profile: AutopilotProfile, settings: PreflightSettings
) -> CheckResult:
    """Which autopilot, which vehicle type, which firmware, and is the profile right."""
    target = endpoint.require_target()
    autopilot = enum_name("MAV_AUTOPILOT", target.autopilot)
    vehicle = enum_name("MAV_TYPE", target.mav_type)
    name = "autopilot"
    heard = f"{autopilot}, {vehicle}, system {target.system}"
    if target.autopilot != profile.autopilot:
        return CheckResult(
            name,
            False,
            f"{heard}, but the {profile.name} profile was forced",
            "drop --autopilot (the profile then follows HEARTBEAT.autopilot) or pass the "
            "autopilot this vehicle runs",
            {"autopilot": autopilot, "profile": profile.name},
        )
    if target.mav_type not in _MULTIROTORS:
        return CheckResult(
            name,
            False,
            f"{heard}: not a multirotor",
            "mavdq flies multirotors only: connect to a copter (PX4 multicopter airframe, "
            "ArduCopter)",
            {"autopilot": autopilot, "vehicle": vehicle},
        )
    asked = await request_autopilot_version(endpoint, profile, settings)
    reply = asked.answer
    if reply is None:
        return CheckResult(
            name,
            False,
            f"{heard}: no AUTOPILOT_VERSION within {settings.reply_timeout_s:g} s "
            f"({asked.attempts} requests)",
            endpoint.unanswered_hint()
            or "the autopilot did not answer MAV_CMD_REQUEST_MESSAGE(AUTOPILOT_VERSION): check "
            "that the link carries our commands (GCS HEARTBEAT and COMMAND_LONG reach it), "
            "that the firmware is current, or raise reply_timeout_s in the preflight config",
            {"autopilot": autopilot, "vehicle": vehicle, "requests": asked.attempts},
        )
    version = decode_flight_sw_version(reply.flight_sw_version)
    values = {"autopilot": autopilot, "vehicle": vehicle, "firmware": str(version)}
    detail = f"{heard}, firmware {version}"
    if profile.name == "ardupilot" and (version.major, version.minor, version.patch) < (
        ARDUPILOT_MIN_VERSION
    ):
        least = ".".join(str(v) for v in ARDUPILOT_MIN_VERSION)
        return CheckResult(
            name,
            False,
            detail,
            f"update to ArduCopter {least} or later: older Copter ignores body rates in "
            "SET_ATTITUDE_TARGET",
            values,
        )
    return CheckResult(name, True, detail, values=values)


@dataclass(frozen=True)
class GroundStationIds:
    """The system ids ArduPilot takes for its ground station's (GCS.cpp
    ``sysid_is_gcs``): ``low`` alone, or ``low..high`` when 4.7's MAV_GCS_SYSID_HI is
    above it."""

    low: int
    high: int
    param: str
    """where ``low`` was read: SYSID_MYGCS, or MAV_GCS_SYSID from 4.7"""

    def counts(self, system: int) -> bool:
        if self.high <= self.low:
            return system == self.low
        return self.low <= system <= self.high

    def describe(self) -> str:
        if self.high <= self.low:
            return f"system {self.low} ({self.param})"
        return f"systems {self.low}..{self.high} ({self.param}..MAV_GCS_SYSID_HI)"


async def _read_system_id(params: ParamClient, name: str) -> int:
    value = (await params.get(name)).value
    if not (math.isfinite(value) and value == int(value) and 0 <= value <= 255):
        raise ValueError(f"{name} = {value} is no system id")
    return int(value)


async def ardupilot_ground_stations(
    endpoint: MavlinkEndpoint, profile: AutopilotProfile
) -> tuple[GroundStationIds | None, str]:
    """ArduPilot's ground station ids, or None and why they could not be read.

    SYSID_MYGCS is MAV_GCS_SYSID from 4.7, which adds MAV_GCS_SYSID_HI: the firmware in
    AUTOPILOT_VERSION says which to ask. Without it both are tried, the older name first
    (an unanswered name costs the parameter retries: ``link.params``)."""
    latest = endpoint.latest("AUTOPILOT_VERSION")
    names = ["SYSID_MYGCS", "MAV_GCS_SYSID"]
    if latest is not None:
        version = decode_flight_sw_version(latest[0].flight_sw_version)
        names = ["MAV_GCS_SYSID"] if (version.major, version.minor) >= (4, 7) else ["SYSID_MYGCS"]
    params = profile.params(endpoint)
    unread: list[str] = []
    for name in names:
        try:
            low = await _read_system_id(params, name)
            high = low
            if name == "MAV_GCS_SYSID":
                high = await _read_system_id(params, "MAV_GCS_SYSID_HI")
        except (LinkError, ValueError) as exc:
            unread.append(str(exc))
            continue
        return GroundStationIds(low, high, name), ""
    return None, "; ".join(unread)


async def check_source_identity(
    endpoint: MavlinkEndpoint, profile: AutopilotProfile
) -> CheckResult:
    """mavdq's own system and component id on the link.

    A no-go when an ArduPilot answered nothing mavdq sent (SYSID_ENFORCE, or a link that
    carries nothing to it). A warning when another member sends as mavdq's own id (a
    ground station at QGroundControl's and MAVProxy's 255/190, mavdq's default), since each
    then takes the other's answers for its own; or when the autopilot's lost-ground-station
    failsafe would count mavdq's HEARTBEATs as another ground station's: on PX4 when mavdq
    beats as MAV_TYPE_GCS, on ArduPilot when its ground station ids (SYSID_MYGCS; 4.7:
    MAV_GCS_SYSID..MAV_GCS_SYSID_HI) hold both mavdq's and that station's system id (read
    only when a ground station is on the link: a flight without one asks nothing)."""
    mav = endpoint.codec.mav
    system, component = mav.srcSystem, mav.srcComponent
    heard = endpoint.packets_from(system, component)
    stations = endpoint.ground_stations()
    values = {"system": system, "component": component, "packets_as_ours": heard}
    ours = f"mavdq is system {system} component {component}"
    name = "MAVLink identity"
    unanswered = endpoint.unanswered_hint()
    if unanswered:
        return CheckResult(
            name, False, f"{ours}; the autopilot answered none of it", unanswered, values
        )
    if heard:
        return CheckResult(
            name,
            True,
            f"{ours}, and {heard} packets came from another member of the link as it",
            "give mavdq an id of its own with --source-system/--source-component (or "
            "link.system_id/component_id): the autopilot's answers to either one (COMMAND_ACK, "
            "PARAM_VALUE) reach both as their own",
            values,
            warning=True,
        )
    if endpoint.require_target().autopilot == mavlink.MAV_AUTOPILOT_ARDUPILOTMEGA:
        # ArduPilot counts every HEARTBEAT from its ground station's system ids, whatever
        # its type (GCS_Common.cpp handle_heartbeat: sysid_is_gcs(msg.sysid)); the ids
        # are read only when a ground station is on the link.
        hiding, why = [], ""
        extra: dict[str, str] = {}
        if stations:
            ids, unread = await ardupilot_ground_stations(endpoint, profile)
            if ids is not None:
                extra["ground_station_ids"] = ids.describe()
                counted = ids.counts(system)
                hiding = [st for st in stations if ids.counts(st[0])] if counted else []
                why = (
                    "ArduPilot's lost-ground-station failsafe (FS_GCS_ENABLE) counts every "
                    f"HEARTBEAT from {ids.describe()}, mavdq's among them, so they keep it alive"
                )
                if not counted:
                    return CheckResult(
                        name,
                        True,
                        f"{ours}; nothing else on the link sends as it, and ArduPilot's "
                        f"ground station is {ids.describe()}: its lost-ground-station "
                        "failsafe counts none of mavdq's HEARTBEATs",
                        values={**values, **extra},
                    )
            else:
                hiding = [station for station in stations if station[0] == system]
                why = (
                    "ArduPilot's lost-ground-station failsafe (FS_GCS_ENABLE) counts every "
                    "HEARTBEAT from that system id, so mavdq's keep it alive if it is its "
                    f"ground station's (SYSID_MYGCS, MAV_GCS_SYSID from 4.7; unread: {unread})"
                )
    else:
        extra = {}
        hiding = stations if endpoint.beats_as_ground_station else []
        why = (
            "mavdq beats as a ground station (MAV_TYPE_GCS), and PX4's lost-ground-station "
            "failsafe (NAV_DLL_ACT) counts every such HEARTBEAT, on any link"
        )
    if hiding:
        other = ", ".join(f"system {s} component {c}" for s, c in hiding)
        return CheckResult(
            name,
            True,
            f"{ours}, beside the ground station {other}: {why}, and may not see that one go",
            "on a companion computer give mavdq the vehicle's system id and component 191 "
            "(--source-system/--source-component): it then beats as "
            "MAV_TYPE_ONBOARD_CONTROLLER, under a system id of its own",
            {**values, "ground_stations": other, **extra},
            warning=True,
        )
    return CheckResult(name, True, f"{ours}; nothing else on the link sends as it", values=values)
