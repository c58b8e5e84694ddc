"""Small helpers the checks share: enum names, who sent a message, asking for one."""

from __future__ import annotations

from mavdq.link.codec import mavlink
from mavdq.link.endpoint import MavlinkEndpoint
from mavdq.link.profiles import AutopilotProfile
from mavdq.link.requests import Asked, from_target, request_message
from mavdq.preflight.settings import PreflightSettings

__all__ = ["ask_for", "enum_name", "from_target"]


def enum_name(enum: str, value: int) -> str:
    entry = mavlink.enums[enum].get(value)
    return entry.name if entry is not None else f"{enum} {value}"


async def ask_for(
    endpoint: MavlinkEndpoint,
    profile: AutopilotProfile,
    settings: PreflightSettings,
    name: str,
    timeout_s: float | None = None,
) -> Asked:
    """One ``name`` message from the target, asked for again every ``link.command.timeout_s``
    until it comes or ``timeout_s`` (default ``reply_timeout_s``) passes; a refusal raises
    :class:`~mavdq.link.errors.CommandRejected`."""
    return await request_message(
        endpoint,
        name,
        resend_s=profile.settings.command.timeout_s,
        timeout_s=settings.reply_timeout_s if timeout_s is None else timeout_s,
    )
