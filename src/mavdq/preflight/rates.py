"""Telemetry arrival rates of the two control streams at the loop rate."""

from __future__ import annotations

import asyncio
import itertools
from dataclasses import dataclass

from mavdq.config.schema import ControllerConfig
from mavdq.link.connection import ConnectionSpec, SerialSpec
from mavdq.link.endpoint import (
    ALL_MESSAGES,
    SEQ_REORDER_WINDOW,
    MavlinkEndpoint,
    Message,
)
from mavdq.link.errors import CommandError
from mavdq.link.profiles import AutopilotProfile
from mavdq.link.streams import CONTROL_STREAMS, request_message_interval
from mavdq.preflight.budget import baud_fix, budget_kwargs, link_budget
from mavdq.preflight.common import from_target
from mavdq.preflight.results import CheckResult
from mavdq.preflight.settings import PreflightSettings


@dataclass(frozen=True, slots=True)
class StreamRate:
    name: str
    requested_hz: float
    count: int
    """distinct samples (a duplicated datagram carries the same ``time_boot_ms``)"""
    window_s: float
    max_gap_s: float
    link_loss: float = 0.0
    """fraction of the target's packets lost on the way, from its sequence numbers"""

    @property
    def rate_hz(self) -> float:
        return self.count / self.window_s

    @property
    def sent_hz(self) -> float:
        """What the autopilot sent, had the link lost nothing."""
        return self.rate_hz / (1.0 - self.link_loss) if self.link_loss < 1.0 else 0.0


class _SequenceLoss:
    """Packets of one source lost on the link, from the gaps in its sequence numbers.

    The MAVLink sequence number advances by one per packet the autopilot sends on this
    link, whatever the message (PX4 per channel, mavlink_main.cpp; ArduPilot per
    channel, GCS_MAVLink), so gaps are losses and an autopilot that merely sends less
    shows none. A late (reordered) packet fills a gap counted before; a repeated number
    is a duplicate.
    """

    def __init__(self) -> None:
        self.last: int | None = None
        self.sent = 0
        self.lost = 0

    def see(self, seq: int) -> None:
        if self.last is None:
            self.last = seq
            return
        step = (seq - self.last) & 0xFF
        if step == 0:
            return  # duplicate
        if step >= SEQ_REORDER_WINDOW:
            self.lost = max(self.lost - 1, 0)  # a late one: it was not lost after all
            return
        self.sent += step
        self.lost += step - 1
        self.last = seq

    @property
    def fraction(self) -> float:
        return self.lost / self.sent if self.sent else 0.0


async def measure_rates(
    endpoint: MavlinkEndpoint, names: tuple[str, ...], requested_hz: float, window_s: float
) -> dict[str, StreamRate]:
    """Distinct samples per second of each stream from the target over ``window_s``, and
    the link's loss over the same window."""
    target = endpoint.require_target()
    accept = from_target(target)
    loop = asyncio.get_running_loop()
    arrivals: dict[str, list[float]] = {name: [] for name in names}
    stamps: dict[str, set[int]] = {name: set() for name in names}
    loss = _SequenceLoss()

    def on_any(msg: Message, _t: float) -> None:
        if accept(msg):
            loss.see(msg.get_seq())

    def on_message(msg: Message, _t: float) -> None:
        if not accept(msg):
            return
        name = msg.get_type()
        stamp = int(getattr(msg, "time_boot_ms", -1))
        if stamp >= 0 and stamp in stamps[name]:
            return  # the same sample again: duplicated on the link
        stamps[name].add(stamp)
        arrivals[name].append(loop.time())

    subscriptions = [endpoint.subscribe(ALL_MESSAGES, on_any)]
    subscriptions += [endpoint.subscribe(name, on_message) for name in names]
    start = loop.time()
    try:
        await asyncio.sleep(window_s)
    finally:
        for subscription in subscriptions:
            subscription.cancel()
    end = loop.time()
    rates = {}
    for name, times in arrivals.items():
        edges = [start, *sorted(times), end]
        max_gap = max(b - a for a, b in itertools.pairwise(edges))
        rates[name] = StreamRate(
            name, requested_hz, len(times), end - start, max_gap, round(loss.fraction, 4)
        )
    return rates


def _rate_fix(
    profile: AutopilotProfile,
    stream: str,
    link: ConnectionSpec | None,
    config: ControllerConfig,
    settings: PreflightSettings,
) -> str:
    if isinstance(link, SerialSpec):
        kwargs = budget_kwargs(config, settings)
        if not link_budget(link.baud, config.loop_rate_hz, **kwargs).fits:
            return baud_fix(link.baud, config.loop_rate_hz, kwargs)
    if profile.name == "ardupilot":
        group = "SRn_EXTRA1" if stream == "ATTITUDE" else "SRn_POSITION"
        return (
            f"raise {group} on this port (ArduCopter/GCS_Mavlink.cpp: {stream} is in that "
            "stream group) or make sure MAV_CMD_SET_MESSAGE_INTERVAL is accepted; on SITL, "
            "check the host is not overloaded"
        )
    # PX4 src/modules/mavlink/module.yaml MAV_${i}_RATE: B/s for all streams of the
    # instance, default 1200, 0 = baudrate/20; streams are slowed to fit; reboot required.
    return (
        "PX4 slows every stream to fit the instance's MAV_n_RATE (B/s for all its streams; "
        "default 1200, 0 = baud/20; reboot after setting): raise it, or the port's baud; on "
        "SITL, check the host is not overloaded"
    )


async def check_rates(
    endpoint: MavlinkEndpoint,
    profile: AutopilotProfile,
    config: ControllerConfig,
    settings: PreflightSettings,
    measure_s: float,
    link: ConnectionSpec | None,
) -> list[CheckResult]:
    """Ask for ATTITUDE and LOCAL_POSITION_NED at the loop rate, then count what arrives.

    The streams are left at that rate (``fly`` asks for the same); a rate below
    ``min_rate_fraction`` or a gap longer than ``failsafe.telemetry_timeout_s`` is a no-go,
    unless the autopilot sent enough and the link lost the rest (its sequence numbers
    say so): then it is a warning.
    """
    rate = config.loop_rate_hz
    refused: dict[str, str] = {}
    commands = profile.commands(endpoint)
    for name in CONTROL_STREAMS:
        try:
            await request_message_interval(commands, name, rate)
        except CommandError as exc:
            refused[name] = str(exc)
    measured = await measure_rates(endpoint, CONTROL_STREAMS, rate, measure_s)
    timeout = config.failsafe.telemetry_timeout_s
    rows = []
    for name in CONTROL_STREAMS:
        m = measured[name]
        detail = (
            f"{m.rate_hz:.1f} Hz of {rate:g} Hz asked, longest gap {m.max_gap_s * 1e3:.0f} ms "
            f"over {m.window_s:.1f} s"
        )
        values = {
            "rate_hz": round(m.rate_hz, 2),
            "requested_hz": rate,
            "max_gap_ms": round(m.max_gap_s * 1e3, 1),
            "link_loss": m.link_loss,
        }
        if m.link_loss >= 0.005:
            detail += f"; the link lost {m.link_loss:.0%} of the autopilot's packets"
        if name in refused:
            detail += f"; SET_MESSAGE_INTERVAL refused: {refused[name]}"
        least = settings.min_rate_fraction * rate
        slow = m.rate_hz < least
        gappy = m.max_gap_s > timeout
        if not slow and not gappy:
            rows.append(CheckResult(f"{name} rate", True, detail, values=values))
            continue
        if slow and not gappy and m.sent_hz >= least and name not in refused:
            # The autopilot sends enough; the link drops it. The loop flies on late ticks
            # (DESIGN §4) as long as no gap reaches the stale-telemetry failsafe.
            rows.append(
                CheckResult(
                    f"{name} rate",
                    True,
                    detail + f" (about {m.sent_hz:.0f} Hz sent)",
                    "a lossy link: the loop runs a late tick for each lost sample; shorten or "
                    "clear the radio link (antennas, interference, air data rate) before "
                    "flying far",
                    values,
                    warning=True,
                )
            )
            continue
        if slow:
            fix = _rate_fix(profile, name, link, config, settings)
        else:
            fix = (
                f"gaps beyond failsafe.telemetry_timeout_s ({timeout * 1e3:.0f} ms) would trip "
                "mavdq's stale-telemetry failsafe: unload the SITL host, shorten the radio "
                "link, or lower loop_rate_hz"
            )
        rows.append(CheckResult(f"{name} rate", False, detail, fix, values))
    return rows
