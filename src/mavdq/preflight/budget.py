"""Serial link arithmetic: can this baud rate carry mavdq's control loop?

Pure functions; ``fly`` uses :func:`link_budget` to warn before flying a slow radio.
"""

from __future__ import annotations

from typing import Any, NamedTuple

from mavdq.config.schema import ControllerConfig
from mavdq.link.connection import SerialSpec
from mavdq.preflight.results import CheckResult
from mavdq.preflight.settings import PreflightSettings

MAVLINK2_OVERHEAD = 12  # 10-byte header + 2-byte CRC (mavlink.io/en/guide/serialization.html)
MAVLINK2_SIGNATURE = 13  # link id + 6-byte timestamp + 6-byte signature, when signing
# Payload bytes at full length (MAVLink 2 may trim trailing zeros; the budget does not
# count on it), from common.xml: ATTITUDE 28, LOCAL_POSITION_NED 28, SET_ATTITUDE_TARGET
# 39 (the thrust_body extension is not sent by mavdq, so it is trimmed), HEARTBEAT 9.
PAYLOAD_BYTES = {
    "ATTITUDE": 28,
    "LOCAL_POSITION_NED": 28,
    "SET_ATTITUDE_TARGET": 39,
    "HEARTBEAT": 9,
}
UART_BITS_PER_BYTE = 10  # 8N1: start bit + 8 data bits + stop bit
STANDARD_BAUDS = (57600, 115200, 230400, 460800, 500000, 921600, 1500000, 2000000)


class LinkBudget(NamedTuple):
    bytes_per_s_needed: float
    bytes_per_s_available: float
    fits: bool


def frame_bytes(name: str, *, signing: bool = False) -> int:
    """Bytes on the wire of one MAVLink 2 frame of ``name`` at full payload length."""
    return PAYLOAD_BYTES[name] + MAVLINK2_OVERHEAD + (MAVLINK2_SIGNATURE if signing else 0)


def link_budget(
    baud: int,
    loop_rate_hz: float,
    *,
    heartbeat_hz: float = 1.0,
    signing: bool = False,
    full_duplex: bool = False,
    max_utilisation: float = 1.0,
) -> LinkBudget:
    """Bytes/s mavdq's control loop needs against what a UART at ``baud`` carries.

    Per tick the autopilot sends ATTITUDE and LOCAL_POSITION_NED and mavdq answers with
    SET_ATTITUDE_TARGET; both sides add a HEARTBEAT at ``heartbeat_hz`` (MAVLink: 1 Hz).
    A radio shares air time, so both directions add up; ``full_duplex`` (a wired UART)
    counts only the busier one. Available is ``baud / 10`` (8N1) times
    ``max_utilisation``. Other streams the autopilot sends are not counted: that is
    what the utilisation margin is for.
    """
    if baud <= 0 or not loop_rate_hz > 0 or heartbeat_hz < 0:
        raise ValueError(f"baud {baud}, loop rate {loop_rate_hz}, heartbeat {heartbeat_hz}")
    if not 0.0 < max_utilisation <= 1.0:
        raise ValueError(f"max_utilisation {max_utilisation} outside (0, 1]")
    heartbeat = frame_bytes("HEARTBEAT", signing=signing) * heartbeat_hz
    down = loop_rate_hz * (
        frame_bytes("ATTITUDE", signing=signing)
        + frame_bytes("LOCAL_POSITION_NED", signing=signing)
    )
    up = loop_rate_hz * frame_bytes("SET_ATTITUDE_TARGET", signing=signing)
    needed = max(down, up) + heartbeat if full_duplex else down + up + 2 * heartbeat
    available = baud / UART_BITS_PER_BYTE * max_utilisation
    return LinkBudget(needed, available, needed <= available)


def lowest_baud_that_fits(loop_rate_hz: float, **kwargs: Any) -> int | None:
    """The lowest standard baud rate whose budget fits, or None if none does."""
    for baud in STANDARD_BAUDS:
        if link_budget(baud, loop_rate_hz, **kwargs).fits:
            return baud
    return None


def budget_kwargs(config: ControllerConfig, settings: PreflightSettings) -> dict[str, Any]:
    return {
        "heartbeat_hz": 1.0 / config.link.heartbeat_period_s,
        "full_duplex": settings.serial_full_duplex,
        "max_utilisation": settings.serial_max_utilisation,
    }


def check_link_budget(
    spec: SerialSpec, config: ControllerConfig, settings: PreflightSettings, signing: bool = False
) -> CheckResult:
    kwargs = {**budget_kwargs(config, settings), "signing": signing}
    rate = config.loop_rate_hz
    budget = link_budget(spec.baud, rate, **kwargs)
    share = budget.bytes_per_s_needed / (spec.baud / UART_BITS_PER_BYTE)
    detail = (
        f"{spec.baud} baud: loop at {rate:g} Hz needs {budget.bytes_per_s_needed:.0f} B/s "
        f"({share:.0%} of {spec.baud // UART_BITS_PER_BYTE} B/s, limit "
        f"{settings.serial_max_utilisation:.0%})"
    )
    values = {
        "baud": spec.baud,
        "bytes_per_s_needed": round(budget.bytes_per_s_needed, 1),
        "bytes_per_s_available": round(budget.bytes_per_s_available, 1),
    }
    if budget.fits:
        return CheckResult("serial link budget", True, detail, values=values)
    return CheckResult(
        "serial link budget", False, detail, baud_fix(spec.baud, rate, kwargs), values
    )


def baud_fix(baud: int, rate: float, kwargs: dict[str, Any]) -> str:
    lowest = lowest_baud_that_fits(rate, **kwargs)
    faster = f"use --baud {lowest} or more" if lowest else "no standard baud fits"
    return (
        f"baud too low for {rate:g} Hz at {baud} baud: {faster} (set the same on the "
        "autopilot's port: PX4 SER_TELn_BAUD, ArduPilot SERIALn_BAUD, and the radio's "
        "serial and air speeds), or lower loop_rate_hz in the controller config"
    )
