"""When things happen in the mock autopilot: the simulated clock, the inbox and outbox,
physics stepping, the control tick and the telemetry streams.

``EventScheduler`` is the sans-IO surface of :class:`~mavdq.sim.autopilot.base.MockAutopilot`:

* ``receive(data, now)``: bytes from the client, arriving at simulated time ``now``
  (processed at once when ``now`` is not ahead of the plant, else when the plant gets there).
* ``advance(until, stop_on_output=False)``: run physics, timers and streams up to
  ``until``; return ``[(delivery_time, packet)]``. A packet emitted at ``t`` is delivered
  at ``t + telemetry.latency_s``. With ``stop_on_output`` it returns as soon as the
  first packet is due, with the plant at that time.

What each event does is elsewhere: bytes go to the protocol handlers (``_process_bytes``,
:mod:`.handlers`), the control tick to the flight state machine (``_control_tick``,
:mod:`.state_machine`), a due stream to its builder or framer (:mod:`.handlers`).
"""

from __future__ import annotations

import heapq
import math
from collections.abc import Callable
from typing import TYPE_CHECKING

from mavdq.sim.autopilot.link import GAPPED_STREAMS, LinkImpairment
from mavdq.sim.autopilot.streams import NAME_OF, STREAMABLE, StreamScheduler

if TYPE_CHECKING:
    from mavdq.link.endpoint import Message
    from mavdq.sim.autopilot.codec import AutopilotCodec
    from mavdq.sim.physics.params import Telemetry
    from mavdq.sim.physics.plant import Plant

EPS = 1e-9


class EventScheduler:
    """The clock, the queues and the stepping loop (a mixin of ``MockAutopilot``)."""

    # from the other parts of MockAutopilot
    plant: Plant
    codec: AutopilotCodec
    boot_t: float
    control_dt: float
    _down_until: float
    _builders: dict[int, Callable[[], Message | None]]
    _framers: dict[int, Callable[[], bytes]]
    _process_bytes: Callable[[bytes], None]
    _control_tick: Callable[[float], None]
    stream_allowed: Callable[[int], bool]

    def _init_scheduler(self, telemetry_cfg: Telemetry, streams_hz: dict[str, float]) -> None:
        plant = self.plant
        self.streams = self._stream_scheduler(streams_hz, plant.t)
        self.link = LinkImpairment(
            latency_s=float(getattr(telemetry_cfg, "latency_s", 0.0)),
            gap_probability=float(getattr(telemetry_cfg, "gap_probability", 0.0)),
            gap_max_s=float(getattr(telemetry_cfg, "gap_max_s", 0.0)),
            rng=plant.telemetry_rng,
        )
        self.dt: float = float(plant.physics_dt)
        self._inbox: list[tuple[float, int, bytes]] = []
        self._outbox: list[tuple[float, int, bytes]] = []
        self._seq = 0
        self._next_control_t = float(plant.t)
        self._last_control_t = float(plant.t)

    @staticmethod
    def _stream_scheduler(streams_hz: dict[str, float], start_t: float) -> StreamScheduler:
        """The default streams, from the flavour's ``streams_hz`` (at boot and after a reboot)."""
        return StreamScheduler({STREAMABLE[name]: hz for name, hz in streams_hz.items()}, start_t)

    # --- clock ----------------------------------------------------------------

    @property
    def now(self) -> float:
        return self.plant.t

    @property
    def uptime(self) -> float:
        return self.now - self.boot_t

    # --- sans-IO interface ----------------------------------------------------

    def receive(self, data: bytes, now: float) -> None:
        """Bytes from the client at simulated time ``now``."""
        if now <= self.plant.t + EPS:
            self._process_bytes(data)
        else:
            self._seq += 1
            heapq.heappush(self._inbox, (now, self._seq, data))

    def advance(self, until: float, stop_on_output: bool = False) -> list[tuple[float, bytes]]:
        """Run to ``until`` (or to the first delivered packet); return ``[(time, bytes)]``."""
        # The lockstep hot path (benchmarks/bench_sim.py): two passes per telemetry tick,
        # so clock, queues and scheduler are read as attributes, not through properties.
        out: list[tuple[float, bytes]] = []
        limit = until - EPS
        plant = self.plant
        dt = self.dt
        outbox = self._outbox  # (reboot clears the queues in place, never replaces them)
        inbox = self._inbox
        while True:
            t = plant.t
            if outbox and outbox[0][0] <= t + EPS:
                due = t + EPS
                while outbox and outbox[0][0] <= due:
                    when, _, packet = heapq.heappop(outbox)
                    out.append((when, packet))
                if stop_on_output:
                    return out
            if t >= limit:
                return out
            # Step on the physics grid: to the first step at or after an event, but never
            # past ``until`` when ``until`` is all that is left.
            steps = math.floor((until - t) / dt + 1e-6)
            if steps <= 0:
                return out  # ``until`` falls inside the current physics step
            target = self._next_control_t
            next_stream = self.streams.next_due  # (a reboot replaces the scheduler)
            if next_stream < target:
                target = next_stream
            if inbox and inbox[0][0] < target:
                target = inbox[0][0]
            if outbox and outbox[0][0] < target:
                target = outbox[0][0]
            if target < limit:
                to_event = math.ceil((target - t) / dt - 1e-6)
                if to_event < steps:
                    steps = to_event if to_event > 1 else 1
            plant.run_steps(steps)
            self._run_events()

    def _run_events(self) -> None:
        t = self.plant.t
        due = t + EPS
        inbox = self._inbox
        while inbox and inbox[0][0] <= due:
            _, _, data = heapq.heappop(inbox)
            self._process_bytes(data)
        if due >= self._next_control_t:
            elapsed = t - self._last_control_t
            self._last_control_t = t
            self._next_control_t += self.control_dt
            if self._next_control_t <= t:
                self._next_control_t = t + self.control_dt
            self._control_tick(max(elapsed, self.dt))
        streams = self.streams
        if due >= streams.next_due:  # StreamScheduler.pop_due's own test, without the call
            for msg_id in streams.pop_due(t):
                self._emit_stream(msg_id)

    # --- output ---------------------------------------------------------------

    def send(self, msg: Message) -> None:
        """Queue a message for the client, delivered after the link's latency."""
        if self._down_until > self.plant.t:
            return  # rebooting: nothing goes out
        self._queue_frame(self.codec.encode(msg))

    def _queue_frame(self, data: bytes) -> None:
        self._seq += 1
        heapq.heappush(self._outbox, (self.plant.t + self.link.latency_s, self._seq, data))

    def _emit_stream(self, msg_id: int) -> None:
        if msg_id in GAPPED_STREAMS and self.link.silenced(self.plant.t):
            return
        if not self.stream_allowed(msg_id):
            return
        framer = self._framers.get(msg_id)
        if framer is not None:
            if self._down_until <= self.plant.t:
                self._queue_frame(framer())
            return
        msg = self._builders[msg_id]()
        if msg is not None:
            self.send(msg)

    def send_message_now(self, msg_id: int) -> bool:
        """Answer MAV_CMD_REQUEST_MESSAGE: False when the message cannot be produced now."""
        builder = self._builders.get(msg_id)
        if builder is None or not self.stream_allowed(msg_id):
            return False
        msg = builder()
        if msg is None:
            return False
        self.send(msg)
        return True

    def describe_stream_rates(self) -> dict[str, float]:
        """Current stream rates in Hz, by message name (for logs and tests)."""
        rates: dict[str, float] = {}
        for msg_id, name in NAME_OF.items():
            interval = self.streams.interval(msg_id)
            if interval:
                rates[name] = 1.0 / interval
        return rates
