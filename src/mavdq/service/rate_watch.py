"""In flight: ATTITUDE and LOCAL_POSITION_NED kept at the rate mavdq asked for.

A link is shared. A ground station beside mavdq (QGroundControl, MAVProxy, a router's
other end) sends its own MAV_CMD_SET_MESSAGE_INTERVAL, and an autopilot keeps one rate
per message per link (PX4 mavlink_receiver.cpp ``set_message_interval`` sets the
instance's stream; ArduPilot GCS_Common.cpp ``set_ap_message_interval`` the channel's),
so the last request wins, whoever sent it. QGroundControl asks for ATTITUDE and
LOCAL_POSITION_NED at a few Hz; at 4 Hz the loop would fly on late ticks and the
stale-telemetry failsafe would fire within a quarter of a second.

:class:`RateWatch` asks for mavdq's rates again (:func:`~mavdq.link.streams.request_streams`,
COMMAND_ACK awaited and resent by :mod:`mavdq.link.requests`), at most once per
``link.streams.reassert_period_s``, when the autopilot's own sequence numbers show that
it, not the link, sends a stream too slowly:

* **silent**: no new sample of a stream for ``silence_share`` of
  ``failsafe.telemetry_timeout_s`` while the autopilot's other packets arrive with no
  gap in their sequence numbers (so none of the missing samples was lost on the way),
  early enough for the next sample to beat the stale-telemetry failsafe. An autopilot
  that sends nothing else (ArduPilot streams only what was asked for) is asked for one
  HEARTBEAT then (MAV_CMD_REQUEST_MESSAGE, once per silence): its answer is the proof;
* **slow**: fewer samples over a period than ``low_rate_fraction`` of the loop rate asks
  for, even counting every packet the link lost in that period as one of the stream's.

A link that goes quiet as a whole (a cut, a freeze) or loses packets is the link
watch's business (:mod:`.link_watch`), never a reason to send commands. Each re-assert
is a warning line and a count in the report (``link.rate_reasserts``).
"""

from __future__ import annotations

import asyncio
import contextlib
import logging
from collections.abc import Callable
from dataclasses import dataclass

from mavdq.link.commands import CommandSender
from mavdq.link.endpoint import SEQ_REORDER_WINDOW, Message
from mavdq.link.errors import LinkError
from mavdq.link.requests import heartbeat_request
from mavdq.link.settings import StreamSettings
from mavdq.link.streams import CONTROL_STREAMS, request_streams

log = logging.getLogger(__name__)

_DUE = 1e-6
"""A timer this close to its time counts as due (lockstep clocks move in physics steps)."""
SEQ_WRAP_MARGIN = 2
"""A silence between two of the autopilot's packets long enough for 256 / this many of
them at its highest measured packet rate leaves their 8-bit sequence step unreliable (it
may have wrapped): such a step counts as a gap."""


@dataclass(slots=True)
class RateWatchStats:
    reasserts: int = 0
    """times mavdq asked for its stream rates again in flight"""
    reassert_failures: int = 0
    """re-asserts refused or never acknowledged"""
    probes: int = 0
    """HEARTBEATs asked for because a stream fell silent and nothing else came"""


@dataclass(slots=True)
class _Stream:
    name: str
    last_t: float = 0.0
    """arrival of its newest sample (or when the watch started)"""
    newest_boot_ms: int = -1
    heard_at: int = 0
    """the autopilot's packets heard up to and including that sample"""
    gaps_at: int = 0
    """sequence gaps seen up to that sample"""
    window_samples: int = 0


class RateWatch:
    """Watches the target's control streams on every packet it sends; re-asserts rates.

    ``commanding()`` tells whether mavdq flies the vehicle right now: only then is
    anything sent, and a re-assert under way is cancelled once it turns false.
    ``warn(text)`` is the flight's status line.
    """

    def __init__(
        self,
        commands: CommandSender,
        source: tuple[int, int],
        *,
        rate_hz: float,
        settings: StreamSettings,
        telemetry_timeout_s: float,
        commanding: Callable[[], bool],
        warn: Callable[[str], None],
    ) -> None:
        self._commands = commands
        self._source = source
        self.rate_hz = rate_hz
        self.period_s = settings.reassert_period_s
        self.low_rate_fraction = settings.low_rate_fraction
        self.silent_s = settings.silence_share * telemetry_timeout_s
        self._commanding = commanding
        self._warn = warn
        self.stats = RateWatchStats()
        self._loop = asyncio.get_running_loop()
        self._streams = {name: _Stream(name) for name in CONTROL_STREAMS}
        self._watching = False
        self._task: asyncio.Task[None] | None = None
        self._next_allowed = 0.0
        self._max_fruitless = settings.max_fruitless_reasserts
        self._fruitless = 0
        """re-asserts in a row without a healthy period after them"""
        self._gave_up = False
        self._timer: asyncio.TimerHandle | None = None
        self._probe = heartbeat_request(commands.endpoint)
        self._probed = False
        """a HEARTBEAT was asked for in this silence (cleared by the next sample)"""
        # the autopilot's sequence numbers
        self._seq: int | None = None
        self._last_packet_t = 0.0
        self._heard = 0
        self._gaps = 0
        self._max_packet_hz = rate_hz * len(CONTROL_STREAMS)
        """the autopilot's highest packet rate measured (at first: what mavdq asked for)"""
        # the current measurement window
        self._window_start = 0.0
        self._window_sent = 0
        self._window_lost = 0
        self._window_unsure = False

    # --- lifecycle ---------------------------------------------------------------------

    def start(self) -> None:
        """Watch from now: silence and the first window count from here."""
        now = self._loop.time()
        self._watching = True
        self._seq = None
        for stream in self._streams.values():
            stream.last_t = now
            stream.heard_at = self._heard
            stream.gaps_at = self._gaps
        self._new_window(now)
        self._probed = False
        self._arm_timer()

    def stop(self) -> None:
        """Watch no more; a re-assert under way is cancelled (nothing follows a landing)."""
        self._watching = False
        if self._timer is not None:
            self._timer.cancel()
            self._timer = None
        if self._task is not None:
            self._task.cancel()
            self._task = None

    async def close(self) -> None:
        task = self._task
        self.stop()
        if task is not None:
            with contextlib.suppress(asyncio.CancelledError):
                await task

    def summary(self) -> dict[str, int]:
        return {
            "rate_reasserts": self.stats.reasserts,
            "rate_reassert_failures": self.stats.reassert_failures,
            "rate_probes": self.stats.probes,
        }

    # --- every packet ------------------------------------------------------------------

    def on_message(self, msg: Message, t: float) -> None:
        """Every message on the link (subscribe to ``ALL_MESSAGES``)."""
        if not self._watching:
            return
        if (msg.get_srcSystem(), msg.get_srcComponent()) != self._source:
            return
        if not self._count(msg.get_seq(), t):
            return  # a duplicate or a late packet: nothing new
        stream = self._streams.get(msg.get_type())
        if stream is not None:
            boot = msg.time_boot_ms
            if boot > stream.newest_boot_ms:
                stream.newest_boot_ms = boot
                stream.last_t = t
                stream.heard_at = self._heard
                stream.gaps_at = self._gaps
                stream.window_samples += 1
                self._probed = False
                if self._timer is None:
                    self._arm_timer()
        if not self._commanding():
            if self._task is not None:
                self._task.cancel()
                self._task = None
            return
        self._check(t)

    def _count(self, seq: int, t: float) -> bool:
        """Account one packet of the autopilot's; False for a duplicate or a late one."""
        last = self._seq
        if last is None:
            step = 1
        else:
            step = (seq - last) & 0xFF
            if step == 0 or step >= SEQ_REORDER_WINDOW:
                return False
        unsure = last is not None and (
            (t - self._last_packet_t) * self._max_packet_hz > 256 / SEQ_WRAP_MARGIN
        )
        self._seq = seq
        self._last_packet_t = t
        self._heard += 1
        self._window_sent += step
        self._window_lost += step - 1
        if step > 1 or unsure:
            self._gaps += 1
            self._window_unsure |= unsure
        return True

    # --- the decision ------------------------------------------------------------------

    def _check(self, t: float) -> None:
        heard, gaps = self._heard, self._gaps
        reasons = [
            f"{s.name} silent for {(t - s.last_t) * 1e3:.0f} ms while the autopilot's other "
            "messages arrive"
            for s in self._streams.values()
            if t - s.last_t >= self.silent_s and heard > s.heard_at and gaps == s.gaps_at
        ]
        elapsed = t - self._window_start
        if elapsed >= self.period_s:
            slow: list[str] = []
            if not self._window_unsure:
                least = self.low_rate_fraction * self.rate_hz * elapsed
                slow = [
                    f"{s.name} at {s.window_samples / elapsed:.1f} Hz over {elapsed:.1f} s"
                    for s in self._streams.values()
                    if s.window_samples + self._window_lost < least
                ]
            if not slow and not reasons and self._task is None:
                self._fruitless = 0  # a healthy period: the last re-assert worked
            reasons += slow
            if elapsed > 0.0:
                self._max_packet_hz = max(self._max_packet_hz, self._window_sent / elapsed)
            self._new_window(t)
        if reasons and self._task is None and t >= self._next_allowed and not self._gave_up:
            if self._fruitless >= self._max_fruitless:
                self._gave_up = True
                text = (
                    f"warning: {'; '.join(reasons)} after {self._fruitless} re-asserts in a "
                    "row: the autopilot or its link cannot send the rate mavdq asked for; "
                    "not asking again in this flight"
                )
                log.info("%s", text)
                self._warn(text)
                return
            self._fruitless += 1
            self._reassert(t, "; ".join(reasons))

    def _arm_timer(self) -> None:
        """At the next moment a stream would count as silent (none while all are)."""
        now = self._loop.time()
        dues = [
            s.last_t + self.silent_s
            for s in self._streams.values()
            if s.last_t + self.silent_s > now + _DUE
        ]
        self._timer = self._loop.call_at(min(dues), self._on_timer) if dues else None

    def _on_timer(self) -> None:
        """A stream is silent and maybe nothing else comes to prove the autopilot sends
        on without it: ask for a HEARTBEAT, whose answer (:meth:`_check`) decides."""
        self._timer = None
        if not self._watching:
            return
        now = self._loop.time()
        silent = any(now - s.last_t >= self.silent_s - _DUE for s in self._streams.values())
        if (
            silent
            and not self._probed
            and self._task is None
            and now >= self._next_allowed
            and self._commanding()
        ):
            self._probed = True
            self.stats.probes += 1
            self._probe(0)
        self._arm_timer()

    def _new_window(self, t: float) -> None:
        self._window_start = t
        self._window_sent = self._window_lost = 0
        self._window_unsure = False
        for stream in self._streams.values():
            stream.window_samples = 0

    def _reassert(self, t: float, why: str) -> None:
        self.stats.reasserts += 1
        self._next_allowed = t + self.period_s
        text = (
            f"warning: {why} ({self.rate_hz:g} Hz asked): another ground station may have "
            f"lowered its rate; asking for mavdq's rates again (re-assert "
            f"{self.stats.reasserts}, at most one per {self.period_s:g} s)"
        )
        log.info("%s", text)
        self._warn(text)
        self._task = self._loop.create_task(self._ask(), name="re-asserting stream rates")

    async def _ask(self) -> None:
        try:
            await request_streams(self._commands, self.rate_hz)
        except LinkError as exc:
            self.stats.reassert_failures += 1
            text = f"warning: asking for the stream rates again failed: {exc}"
            log.info("%s", text)
            self._warn(text)
        finally:
            if self._task is asyncio.current_task():
                self._task = None
            self._new_window(self._loop.time())  # measure what follows the request
