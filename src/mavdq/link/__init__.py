"""The client link layer: connection strings, transports, the MAVLink endpoint, commands,
parameters, stream requests, .tlog recording and the autopilot profiles.

Typical use::

    settings = load_link_settings("configs/x650.yaml")
    async with TlogWriter(log_dir / "flight.tlog", settings.tlog_flush_period_s) as tlog:
        endpoint = await connect("udpin:0.0.0.0:14540", settings, tlog=tlog)
        target = await endpoint.wait_target()
        profile = profile_for(target.autopilot, settings)
        await request_streams(profile.commands(endpoint), rate_hz=100.0)
"""

from mavdq.link.codec import GCS_COMPONENT_ID, GCS_SYSTEM_ID, MavlinkCodec, SigningKey, mavlink
from mavdq.link.commands import CommandAck, CommandSender
from mavdq.link.connection import ConnectionSpec, SerialSpec, TcpSpec, UdpSpec, parse_connection
from mavdq.link.endpoint import (
    LinkStats,
    MavlinkEndpoint,
    MessageQueue,
    Subscription,
    Target,
    connect,
)
from mavdq.link.errors import CommandError, CommandRejected, CommandTimeout, LinkError, ParamError
from mavdq.link.params import ParamClient, ParamEncoding, ParamValue
from mavdq.link.profiles import (
    ArduPilotProfile,
    AutopilotProfile,
    ParamProblem,
    Px4Profile,
    profile_for,
)
from mavdq.link.settings import LinkSettings, load_link_settings, parse_link_settings
from mavdq.link.streams import request_message_interval, request_streams
from mavdq.link.tlog import TlogSink, TlogWriter
from mavdq.link.transport import Transport
from mavdq.link.transports import open_transport

__all__ = [
    "GCS_COMPONENT_ID",
    "GCS_SYSTEM_ID",
    "ArduPilotProfile",
    "AutopilotProfile",
    "CommandAck",
    "CommandError",
    "CommandRejected",
    "CommandSender",
    "CommandTimeout",
    "ConnectionSpec",
    "LinkError",
    "LinkSettings",
    "LinkStats",
    "MavlinkCodec",
    "MavlinkEndpoint",
    "MessageQueue",
    "ParamClient",
    "ParamEncoding",
    "ParamError",
    "ParamProblem",
    "ParamValue",
    "Px4Profile",
    "SerialSpec",
    "SigningKey",
    "Subscription",
    "Target",
    "TcpSpec",
    "TlogSink",
    "TlogWriter",
    "Transport",
    "UdpSpec",
    "connect",
    "load_link_settings",
    "mavlink",
    "open_transport",
    "parse_connection",
    "parse_link_settings",
    "profile_for",
    "request_message_interval",
    "request_streams",
]
