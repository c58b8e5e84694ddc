"""A faulty link between mavdq and an autopilot: loss, duplication, reordering, freezes
and cuts, seeded so a test run can be repeated.

Two carriers share one sans-IO fault model (:class:`FaultModel`):

* :class:`FaultRelay`, a loopback UDP relay for flights over real sockets::

      mavdq sim --listen udpout:127.0.0.1:A  ->  [A relay B]  <-  mavdq fly --connect udpout:...:B

  Each side's peer is whoever last sent to it, so both ends use ``udpout`` and the
  relay learns them from their first datagram. ``mavdq relay`` runs one.
* :class:`FaultyLink`, a :class:`~mavdq.link.transport.Transport` wrapper for the
  built-in mock's in-process link, where the same faults fall on the virtual clock.

Directions: ``up`` is client → autopilot, ``down`` is autopilot → client. Every
datagram is one MAVLink packet (both mavdq and the mock send one per datagram). The
random draws for loss, duplication and reordering come from one generator per
direction and message id, seeded from ``seed``: however the packets of different
streams interleave in time, the k-th HEARTBEAT of a run meets the same fate.
"""

from __future__ import annotations

import asyncio
import contextlib
import heapq
import itertools
import random
import threading
from collections.abc import Callable, Coroutine
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any, Literal, TypeVar

from pymavlink.dialects.v20 import all as mavlink

if TYPE_CHECKING:
    from mavdq.link.transport import Transport

Direction = Literal["up", "down"]
_T = TypeVar("_T")
HELD_STEP_S = 1e-6
"""datagrams released by a freeze are due this far apart (each after the one before)"""
DIRECTIONS: tuple[Direction, ...] = ("up", "down")
Address = tuple[Any, ...]


@dataclass(frozen=True, slots=True)
class FaultProfile:
    """Steady faults of one direction; probabilities per datagram."""

    loss: float = 0.0
    duplicate: float = 0.0
    reorder: float = 0.0
    reorder_delay_s: float = 0.03
    """a reordered datagram is held this long, so the ones after it overtake it"""

    def __post_init__(self) -> None:
        for name in ("loss", "duplicate", "reorder"):
            value = getattr(self, name)
            if not 0.0 <= value <= 1.0:
                raise ValueError(f"{name} must be a probability in [0, 1], got {value}")
        if self.reorder_delay_s < 0.0:
            raise ValueError(f"reorder_delay_s must be >= 0, got {self.reorder_delay_s}")


@dataclass(slots=True)
class DirectionStats:
    received: int = 0
    delivered: int = 0
    lost: int = 0
    duplicated: int = 0
    reordered: int = 0
    frozen: int = 0
    cut: int = 0


def message_id(data: bytes) -> int:
    """The message id in a MAVLink 1 or 2 header (-1 if it is not a MAVLink packet)."""
    if len(data) >= 10 and data[0] == 0xFD:
        return data[7] | (data[8] << 8) | (data[9] << 16)
    if len(data) >= 6 and data[0] == 0xFE:
        return data[5]
    return -1


class FaultModel:
    """Decides what becomes of each datagram: ``route`` gives ``[(deliver_at, data)]``."""

    def __init__(self, seed: int = 0) -> None:
        self.seed = seed
        self.profiles: dict[Direction, FaultProfile] = dict.fromkeys(DIRECTIONS, FaultProfile())
        self.stats: dict[Direction, DirectionStats] = {d: DirectionStats() for d in DIRECTIONS}
        self._freeze_until: dict[Direction, float] = dict.fromkeys(DIRECTIONS, -1.0)
        self._cut_until: dict[Direction, float] = dict.fromkeys(DIRECTIONS, -1.0)
        self._held_until: dict[Direction, float] = dict.fromkeys(DIRECTIONS, -1.0)
        self._rngs: dict[tuple[Direction, int], random.Random] = {}

    def set_profile(self, profile: FaultProfile, direction: Direction | None = None) -> None:
        for d in _directions(direction):
            self.profiles[d] = profile

    def freeze(self, now: float, seconds: float, direction: Direction | None = None) -> None:
        """Hold everything for ``seconds``, then deliver it at once, in order."""
        for d in _directions(direction):
            self._freeze_until[d] = max(self._freeze_until[d], now + seconds)

    def cut(self, now: float, seconds: float, direction: Direction | None = None) -> None:
        """Drop everything for ``seconds``."""
        for d in _directions(direction):
            self._cut_until[d] = max(self._cut_until[d], now + seconds)

    def _rng(self, direction: Direction, data: bytes) -> random.Random:
        key = (direction, message_id(data))
        rng = self._rngs.get(key)
        if rng is None:
            rng = self._rngs[key] = random.Random(f"{self.seed}:{key[0]}:{key[1]}")
        return rng

    def route(self, direction: Direction, data: bytes, now: float) -> list[tuple[float, bytes]]:
        stats = self.stats[direction]
        stats.received += 1
        if now < self._cut_until[direction]:
            stats.cut += 1
            return []
        profile = self.profiles[direction]
        rng = self._rng(direction, data)
        # Always three draws, so a probability change alters fates, not the sequence.
        lose, dup, late = rng.random(), rng.random(), rng.random()
        if lose < profile.loss:
            stats.lost += 1
            return []
        at = now
        if late < profile.reorder:
            stats.reordered += 1
            at = now + profile.reorder_delay_s
        elif at < self._held_until[direction] or at < self._freeze_until[direction]:
            # Behind a freeze, in arrival order: each one is due a microsecond after the
            # one before, so the due times alone give the order (the carriers' outboxes
            # also keep datagrams due at the same instant in arrival order).
            if at < self._freeze_until[direction]:
                stats.frozen += 1
            at = max(self._freeze_until[direction], self._held_until[direction] + HELD_STEP_S)
            self._held_until[direction] = at
        out = [(at, data)]
        if dup < profile.duplicate:
            stats.duplicated += 1
            out.append((at, data))
        stats.delivered += len(out)
        return out


def _directions(direction: Direction | None) -> tuple[Direction, ...]:
    if direction is None:
        return DIRECTIONS
    if direction not in DIRECTIONS:
        raise ValueError(f"direction must be 'up' or 'down', got {direction!r}")
    return (direction,)


class _Outbox:
    """One direction's way out of a carrier: datagrams leave in the order they are due,
    those due at the same instant in the order the model routed them.

    A datagram is never sent ahead of one routed before it that is due no later. A loop
    that runs late reads a datagram that came after a freeze (or after a delay) before it
    runs the timers of the ones held until then, though those are due first: handing the
    new one straight on would overtake them. So it waits behind them, and whatever is
    overdue leaves with it, in order. Only a later due time (a deliberately reordered
    datagram, :attr:`FaultProfile.reorder`) lets a datagram be overtaken.
    """

    def __init__(self, deliver: Callable[[bytes], None]) -> None:
        self._deliver = deliver
        self._held: list[tuple[float, int, bytes]] = []  # a heap: (due, arrival, data)
        self._arrivals = itertools.count()
        self._timer: asyncio.TimerHandle | None = None

    def post(
        self, loop: asyncio.AbstractEventLoop, routed: list[tuple[float, bytes]], now: float
    ) -> None:
        for at, data in routed:
            if at <= now and not self._held:
                self._deliver(data)  # nothing ahead of it: on at once
            else:
                heapq.heappush(self._held, (at, next(self._arrivals), data))
        self._release(loop, now)

    def _release(self, loop: asyncio.AbstractEventLoop, now: float) -> None:
        """Send everything due by ``now``, in order, then wait for the next one due."""
        held = self._held
        try:
            while held and held[0][0] <= now:
                self._deliver(heapq.heappop(held)[2])
        finally:
            if held:
                due = held[0][0]
                if self._timer is None or self._timer.when() > due:
                    if self._timer is not None:
                        self._timer.cancel()
                    self._timer = loop.call_at(due, self._on_timer, loop, due)

    def discard(self) -> None:
        """Drop what is still held and its timer (the carrier closed: nothing leaves)."""
        if self._timer is not None:
            self._timer.cancel()
            self._timer = None
        self._held.clear()

    def _on_timer(self, loop: asyncio.AbstractEventLoop, due: float) -> None:
        self._timer = None
        # asyncio runs a timer up to its clock resolution early: it is due all the same.
        self._release(loop, max(loop.time(), due))


# --- what crosses the relay, as a test wants to know it ----------------------------------


@dataclass(slots=True)
class LinkMonitor:
    """What the relay saw of the autopilot and the client, parsed with pymavlink."""

    heartbeats: int = 0
    armed: bool = False
    base_mode: int = 0
    custom_mode: int = 0
    time_boot_ms: int = 0
    setpoints: int = 0
    """SET_ATTITUDE_TARGET from the client"""
    commands: list[int] = field(default_factory=list)
    """COMMAND_LONG ids from the client, in order"""
    _parsers: dict[Direction, mavlink.MAVLink] = field(default_factory=dict)

    def __post_init__(self) -> None:
        for direction in DIRECTIONS:
            parser = mavlink.MAVLink(None)
            parser.robust_parsing = True
            self._parsers[direction] = parser

    def observe(self, direction: Direction, data: bytes) -> None:
        for msg in self._parsers[direction].parse_buffer(data) or []:
            kind = msg.get_type()
            if direction == "down" and msg.get_srcComponent() == mavlink.MAV_COMP_ID_AUTOPILOT1:
                if kind == "HEARTBEAT":
                    self.heartbeats += 1
                    self.base_mode = msg.base_mode
                    self.custom_mode = msg.custom_mode
                    self.armed = bool(msg.base_mode & mavlink.MAV_MODE_FLAG_SAFETY_ARMED)
                elif kind == "ATTITUDE":
                    self.time_boot_ms = msg.time_boot_ms
            elif direction == "up":
                if kind == "SET_ATTITUDE_TARGET":
                    self.setpoints += 1
                elif kind == "COMMAND_LONG":
                    self.commands.append(msg.command)


# --- the UDP relay ---------------------------------------------------------------------


class _Side(asyncio.DatagramProtocol):
    def __init__(self, relay: FaultRelay, direction: Direction) -> None:
        self.relay = relay
        self.direction = direction  # what arrives here travels this way
        self.transport: asyncio.DatagramTransport | None = None
        self.peer: Address | None = None
        self.sent = 0  # datagrams that left this side (none until its peer has spoken)

    def connection_made(self, transport: asyncio.BaseTransport) -> None:
        self.transport = transport  # type: ignore[assignment]

    def datagram_received(self, data: bytes, addr: Address) -> None:
        self.peer = addr
        self.relay._forward(self.direction, data)

    def error_received(self, exc: Exception) -> None:
        pass  # ICMP port unreachable while the other end is not up yet

    def send(self, data: bytes) -> None:
        if self.transport is not None and self.peer is not None:
            self.transport.sendto(data, self.peer)
            self.sent += 1


class FaultRelay:
    """Loopback UDP relay with faults: ``autopilot_port`` faces the autopilot,
    ``client_port`` faces mavdq. Ports 0 pick free ones (read them after ``start``)."""

    def __init__(
        self,
        *,
        autopilot_port: int = 0,
        client_port: int = 0,
        seed: int = 0,
        host: str = "127.0.0.1",
        monitor: bool = True,
    ) -> None:
        self.host = host
        self.model = FaultModel(seed)
        self.monitor = LinkMonitor() if monitor else None
        self._ports = (autopilot_port, client_port)
        self._autopilot_side = _Side(self, "down")  # the autopilot's datagrams arrive here
        self._client_side = _Side(self, "up")  # and the client's here
        self._outboxes: dict[Direction, _Outbox] = {
            "down": _Outbox(self._client_side.send),
            "up": _Outbox(self._autopilot_side.send),
        }
        self._loop: asyncio.AbstractEventLoop | None = None
        self.autopilot_port = 0
        self.client_port = 0

    async def start(self) -> FaultRelay:
        loop = asyncio.get_running_loop()
        self._loop = loop
        for side, port in zip((self._autopilot_side, self._client_side), self._ports, strict=True):
            await loop.create_datagram_endpoint(
                lambda side=side: side,  # type: ignore[misc]  # (a lambda's default: untyped)
                local_addr=(self.host, port),
            )
        assert self._autopilot_side.transport is not None and self._client_side.transport
        self.autopilot_port = self._autopilot_side.transport.get_extra_info("sockname")[1]
        self.client_port = self._client_side.transport.get_extra_info("sockname")[1]
        return self

    def sent(self, direction: Direction) -> int:
        """Datagrams that left the relay going ``direction`` (to a known peer)."""
        return (self._client_side if direction == "down" else self._autopilot_side).sent

    def close(self) -> None:
        for side in (self._autopilot_side, self._client_side):
            if side.transport is not None:
                side.transport.close()
                side.transport = None

    def _now(self) -> float:
        assert self._loop is not None
        return self._loop.time()

    def _forward(self, direction: Direction, data: bytes) -> None:
        if self.monitor is not None:
            self.monitor.observe(direction, data)
        now = self._now()
        assert self._loop is not None
        self._outboxes[direction].post(self._loop, self.model.route(direction, data, now), now)

    # --- what a test does -------------------------------------------------------------

    def set_profile(self, profile: FaultProfile, direction: Direction | None = None) -> None:
        self.model.set_profile(profile, direction)

    def freeze(self, seconds: float, direction: Direction | None = None) -> None:
        self.model.freeze(self._now(), seconds, direction)

    def cut(self, seconds: float, direction: Direction | None = None) -> None:
        self.model.cut(self._now(), seconds, direction)

    def inject(self, direction: Direction, data: bytes) -> None:
        """Send ``data`` on as if it had arrived (``up``: to the autopilot), without faults."""
        (self._autopilot_side if direction == "up" else self._client_side).send(data)


class RelayThread:
    """A :class:`FaultRelay` on its own event loop in a thread, for synchronous tests.

    ``with RelayThread(seed=1) as relay: relay.call(relay.relay.cut, 5.0)``
    """

    def __init__(self, **relay_kwargs: Any) -> None:
        self.relay = FaultRelay(**relay_kwargs)
        self._loop = asyncio.new_event_loop()
        self._thread = threading.Thread(target=self._loop.run_forever, daemon=True)

    def __enter__(self) -> RelayThread:
        self._thread.start()
        self.run(self.relay.start())
        return self

    def __exit__(self, *exc: object) -> None:
        with contextlib.suppress(RuntimeError):
            self.call(self.relay.close)
        self._loop.call_soon_threadsafe(self._loop.stop)
        self._thread.join(timeout=5.0)
        if not self._thread.is_alive():
            self._loop.close()

    def run(self, coro: Coroutine[Any, Any, _T], timeout: float = 5.0) -> _T:
        return asyncio.run_coroutine_threadsafe(coro, self._loop).result(timeout)

    def call(self, fn: Callable[..., _T], *args: Any, timeout: float = 5.0) -> _T:
        """Run ``fn(*args)`` on the relay's loop and return what it returns."""

        async def on_loop() -> _T:
            return fn(*args)

        return self.run(on_loop(), timeout)


# --- the same faults on an in-process link ------------------------------------------------


class FaultyLink:
    """Wraps a Transport (the built-in mock's lockstep link): ``send`` goes up, what the
    inner transport receives comes down, both through a :class:`FaultModel` on the
    running event loop's clock (the mock's virtual time in lockstep)."""

    def __init__(self, inner: Transport, model: FaultModel) -> None:
        self.inner = inner
        self.model = model
        self._receiver: Callable[[bytes], None] = lambda data: None
        self._up = _Outbox(lambda data: self.inner.send(data))
        self._down = _Outbox(lambda data: self._receiver(data))
        inner.set_receiver(self._on_bytes)

    def send(self, data: bytes) -> None:
        loop = asyncio.get_running_loop()
        now = loop.time()
        self._up.post(loop, self.model.route("up", data, now), now)

    def set_receiver(self, callback: Callable[[bytes], None]) -> None:
        self._receiver = callback

    def close(self) -> None:
        self._up.discard()  # a held datagram must not go out on a closed transport
        self._down.discard()
        self.inner.close()

    def _on_bytes(self, data: bytes) -> None:
        loop = asyncio.get_running_loop()
        now = loop.time()
        self._down.post(loop, self.model.route("down", data, now), now)
