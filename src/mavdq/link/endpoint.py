"""The asyncio MAVLink endpoint: one transport, one parser, subscribers called in the reader.

Receive path, per datagram or read: one ``parse_buffer``, then for each packet the
tlog sink, the sequence check, the inbound filters and the subscribers of its type,
all synchronously, with the arrival time read once from the injectable clock. No
task is created per message; awaiting code uses one-shot futures
(:meth:`MavlinkEndpoint.wait_message`) or a :class:`MessageQueue`.
"""

from __future__ import annotations

import asyncio
import contextlib
import logging
import time
from collections.abc import Callable
from dataclasses import dataclass
from types import TracebackType
from typing import Any, Protocol

from mavdq.link.codec import MavlinkCodec, mavlink
from mavdq.link.connection import parse_connection
from mavdq.link.errors import LinkError
from mavdq.link.settings import LinkSettings
from mavdq.link.signing import is_mavlink1_frame, is_signed_frame
from mavdq.link.tlog import TlogSink
from mavdq.link.transport import Transport
from mavdq.link.transports import open_transport

log = logging.getLogger(__name__)


class Message(Protocol):
    """A decoded MAVLink message: what pymavlink's ``MAVLink_message`` is to mavdq.

    pymavlink ships no types and makes its message classes from the dialect XML, so
    each payload field (``msg.custom_mode``, ``msg.param_id``, ...) is looked up by
    name and is ``Any`` here (``__getattr__``); its meaning is the message's in
    common.xml. The accessors mavdq relies on are typed. Every pymavlink message (and
    any object with these methods and a ``__getattr__``) is a ``Message``.
    """

    def get_type(self) -> str:
        """The message's name, e.g. ``"HEARTBEAT"`` (``"BAD_DATA"`` for garbage)."""
        ...

    def get_msgId(self) -> int: ...

    def get_srcSystem(self) -> int: ...

    def get_srcComponent(self) -> int: ...

    def get_seq(self) -> int: ...

    def get_msgbuf(self) -> bytearray:
        """The packet as received (or as last packed), header and CRC included."""
        ...

    def pack(self, mav: mavlink.MAVLink, force_mavlink1: bool = False) -> bytes: ...

    def __getattr__(self, name: str) -> Any: ...


MessageCallback = Callable[[Message, float], None]
"""``callback(message, arrival_time)``; arrival time from the endpoint's clock, seconds."""
InboundFilter = Callable[[Message], bool]
"""``True`` lets a message through to the subscribers (drops foreign systems, replays)."""

ALL_MESSAGES = "*"
SEQ_REORDER_WINDOW = 128
"""A sequence number this far or more "ahead" of the newest is taken as a late packet."""


ONBOARD_COMPUTERS = frozenset(
    range(mavlink.MAV_COMP_ID_ONBOARD_COMPUTER, mavlink.MAV_COMP_ID_ONBOARD_COMPUTER4 + 1)
)
"""MAV_COMP_ID_ONBOARD_COMPUTER..4 (191-194): as one of them mavdq beats as a companion"""


def heartbeat_type(component_id: int) -> int:
    """What mavdq's HEARTBEAT says it is: MAV_TYPE_ONBOARD_CONTROLLER as an onboard
    computer, else MAV_TYPE_GCS. PX4 takes every MAV_TYPE_GCS HEARTBEAT, on any link, for
    its ground station (Commander: ``telemetry_status.heartbeat_type_gcs``, NAV_DLL_ACT), so
    a companion beating as one would hide the real ground station's loss."""
    if component_id in ONBOARD_COMPUTERS:
        return int(mavlink.MAV_TYPE_ONBOARD_CONTROLLER)
    return int(mavlink.MAV_TYPE_GCS)


def is_vehicle_heartbeat(msg: Message) -> bool:
    """A HEARTBEAT an autopilot sends, not a ground station's or a companion's.

    A shared link carries the HEARTBEATs of every member: QGroundControl and MAVProxy
    send MAV_TYPE_GCS, companion computers, cameras and gimbals MAV_AUTOPILOT_INVALID
    (MAVLink heartbeat protocol), often under the vehicle's own system id (MAVROS
    defaults to system 1). None of them shows the vehicle's mode, arming or presence.
    """
    return bool(msg.autopilot != mavlink.MAV_AUTOPILOT_INVALID and msg.type != mavlink.MAV_TYPE_GCS)


@dataclass(slots=True)
class LinkStats:
    """Counters since the endpoint started; ``seq_drops`` sums the gaps of every source."""

    packets_in: int = 0
    packets_out: int = 0
    bytes_in: int = 0
    bytes_out: int = 0
    parse_errors: int = 0
    seq_drops: int = 0
    seq_duplicates: int = 0
    seq_reordered: int = 0
    filtered: int = 0
    callback_errors: int = 0
    unsigned_rejected: int = 0
    """unsigned packets dropped because this link signs (``--signing-key``)"""
    mavlink1_rejected: int = 0
    """of those, MAVLink 1 packets (which cannot be signed)"""
    bad_signatures: int = 0
    """signed packets dropped for a wrong key or a replayed timestamp"""
    signed_heartbeats: int = 0
    """signed HEARTBEATs from the target while this link does not sign"""


@dataclass(frozen=True, slots=True)
class Target:
    """The autopilot we fly: the first one heard, or the one ``sysid=`` named."""

    system: int
    component: int
    autopilot: int  # MAV_AUTOPILOT_*
    mav_type: int  # MAV_TYPE_*


class Subscription:
    """Returned by :meth:`MavlinkEndpoint.subscribe`; ``cancel()`` stops the callbacks."""

    def __init__(self, cancel: Callable[[], None]) -> None:
        self._cancel: Callable[[], None] | None = cancel

    def cancel(self) -> None:
        if self._cancel is not None:
            self._cancel()
            self._cancel = None


class MessageQueue:
    """Messages collected in arrival order, for exchanges with several replies."""

    def __init__(
        self,
        endpoint: MavlinkEndpoint,
        msg_types: tuple[str, ...],
        predicate: InboundFilter | None,
    ) -> None:
        self._queue: asyncio.Queue[Message] = asyncio.Queue()
        self._predicate = predicate
        self._subscriptions = [endpoint.subscribe(t, self._on_message) for t in msg_types]

    def _on_message(self, msg: Message, _t: float) -> None:
        if self._predicate is None or self._predicate(msg):
            self._queue.put_nowait(msg)

    async def get(self, timeout: float) -> Message:
        """The next message; ``TimeoutError`` if none arrives within ``timeout`` s."""
        return await asyncio.wait_for(self._queue.get(), timeout)

    def drain(self) -> list[Message]:
        """The messages collected and not taken yet (what came behind an exchange's answer)."""
        left: list[Message] = []
        while not self._queue.empty():
            left.append(self._queue.get_nowait())
        return left

    def close(self) -> None:
        for subscription in self._subscriptions:
            subscription.cancel()

    def __enter__(self) -> MessageQueue:
        return self

    def __exit__(
        self,
        exc_type: type[BaseException] | None,
        exc: BaseException | None,
        tb: TracebackType | None,
    ) -> None:
        self.close()


class MavlinkEndpoint:
    """Send messages, receive them into subscribers, keep the GCS heartbeat and the target.

    Works over any :class:`~mavdq.link.transport.Transport`. ``clock`` stamps arrivals
    (monotonic seconds; a lockstep mock passes its virtual clock), ``wall_clock``
    stamps the tlog (UNIX seconds).
    """

    def __init__(
        self,
        transport: Transport,
        settings: LinkSettings,
        *,
        name: str,
        sysid: int | None = None,
        codec: MavlinkCodec | None = None,
        tlog: TlogSink | None = None,
        clock: Callable[[], float] = time.monotonic,
        wall_clock: Callable[[], float] = time.time,
    ) -> None:
        self.name = name
        self.settings = settings
        self.stats = LinkStats()
        self.codec = (
            codec if codec is not None else MavlinkCodec(settings.system_id, settings.component_id)
        )
        self.transport = transport
        self.answered = False
        """the target answered: a COMMAND_ACK addressed to mavdq, or a PARAM_VALUE from it"""
        self._ground_stations: set[tuple[int, int]] = set()
        self._sysid = sysid
        self._tlog = tlog
        self._tlog_inbound: list[Message] = []
        """received messages not yet in the tlog (:meth:`_record_inbound`)"""
        self._tlog_inbound_us = 0
        self._clock = clock
        self._wall_clock = wall_clock
        self._t0 = clock()
        self._subscribers: dict[str, tuple[MessageCallback, ...]] = {}
        self._filters: tuple[InboundFilter, ...] = ()
        self._latest: dict[str, tuple[Message, float]] = {}
        self._last_seq: dict[tuple[int, int], int] = {}
        self._packets_from: dict[tuple[int, int], int] = {}
        self._target: Target | None = None
        self._target_heard = asyncio.Event()
        self._target_heartbeat: tuple[Message, float] | None = None
        self._heartbeat_task: asyncio.Task[None] | None = None
        self._gcs_heartbeat = mavlink.MAVLink_heartbeat_message(
            type=heartbeat_type(self.codec.mav.srcComponent),
            autopilot=mavlink.MAV_AUTOPILOT_INVALID,
            base_mode=0,
            custom_mode=0,
            system_status=mavlink.MAV_STATE_ACTIVE,
            mavlink_version=3,
        )
        self.subscribe("COMMAND_ACK", self._on_command_ack)
        self.subscribe("PARAM_VALUE", self._on_param_value)
        transport.set_receiver(self._on_bytes)

    # --- lifecycle -------------------------------------------------------------

    def start(self, heartbeat: bool = True) -> None:
        """Begin the 1 Hz GCS heartbeat (a lockstep caller may send its own instead)."""
        if heartbeat and self._heartbeat_task is None:
            self._heartbeat_task = asyncio.create_task(self._heartbeat_loop(), name="gcs heartbeat")

    async def close(self) -> None:
        if self._heartbeat_task is not None:
            self._heartbeat_task.cancel()
            with contextlib.suppress(asyncio.CancelledError):
                await self._heartbeat_task
            self._heartbeat_task = None
        self.transport.close()

    async def __aenter__(self) -> MavlinkEndpoint:
        return self

    async def __aexit__(
        self,
        exc_type: type[BaseException] | None,
        exc: BaseException | None,
        tb: TracebackType | None,
    ) -> None:
        await self.close()

    async def _heartbeat_loop(self) -> None:
        while True:
            self.send_heartbeat()
            await asyncio.sleep(self.settings.heartbeat_period_s)

    # --- sending -----------------------------------------------------------------

    def send(self, msg: Message) -> None:
        """Encode once, write the raw bytes, record them in the tlog."""
        data = self.codec.encode(msg)
        self.transport.send(data)
        self.stats.packets_out += 1
        self.stats.bytes_out += len(data)
        if self._tlog is not None:
            if self._tlog_inbound:
                self._record_inbound()
            self._tlog(int(self._wall_clock() * 1e6), data)

    def send_heartbeat(self) -> None:
        """One HEARTBEAT of mavdq's own (MAV_AUTOPILOT_INVALID; MAV_TYPE_GCS, or
        MAV_TYPE_ONBOARD_CONTROLLER as an onboard computer: :func:`heartbeat_type`)."""
        self.send(self._gcs_heartbeat)

    def time_boot_ms(self) -> int:
        """Milliseconds since this endpoint was created, for ``time_boot_ms`` fields."""
        return int((self._clock() - self._t0) * 1000) & 0xFFFFFFFF

    # --- receiving ---------------------------------------------------------------

    def subscribe(self, msg_type: str, callback: MessageCallback) -> Subscription:
        """Call ``callback(msg, arrival_time)`` for each ``msg_type`` (``"*"``: every message)."""
        self._subscribers[msg_type] = (*self._subscribers.get(msg_type, ()), callback)

        def cancel() -> None:
            remaining = tuple(
                cb for cb in self._subscribers.get(msg_type, ()) if cb is not callback
            )
            if remaining:
                self._subscribers[msg_type] = remaining
            else:
                self._subscribers.pop(msg_type, None)

        return Subscription(cancel)

    def add_filter(self, accept: InboundFilter) -> Subscription:
        """Drop inbound messages for which ``accept`` is false (before any subscriber)."""
        self._filters = (*self._filters, accept)

        def cancel() -> None:
            self._filters = tuple(f for f in self._filters if f is not accept)

        return Subscription(cancel)

    async def wait_message(
        self, msg_type: str, timeout: float, predicate: InboundFilter | None = None
    ) -> Message:
        """The next ``msg_type`` passing ``predicate``; ``TimeoutError`` after ``timeout`` s."""
        future: asyncio.Future[Message] = asyncio.get_running_loop().create_future()

        def on_message(msg: Message, _t: float) -> None:
            if future.done():
                return
            try:
                wanted = predicate is None or predicate(msg)
            except Exception as exc:  # the waiter sees its own predicate's error
                future.set_exception(exc)
                return
            if wanted:
                future.set_result(msg)

        subscription = self.subscribe(msg_type, on_message)
        try:
            return await asyncio.wait_for(future, timeout)
        finally:
            subscription.cancel()

    def queue(self, *msg_types: str, predicate: InboundFilter | None = None) -> MessageQueue:
        """Collect every matching message of these types from now on (a context manager)."""
        return MessageQueue(self, msg_types, predicate)

    def latest(self, msg_type: str) -> tuple[Message, float] | None:
        """The newest ``msg_type`` received and its arrival time, if any."""
        return self._latest.get(msg_type)

    def _on_bytes(self, data: bytes) -> None:
        t = self._clock()
        stats = self.stats
        stats.bytes_in += len(data)
        messages = self.codec.decode(data)
        if not messages:
            return
        tlog = self._tlog is not None
        if tlog:
            self._tlog_inbound_us = int(self._wall_clock() * 1e6)
        try:
            self._dispatch(messages, t, tlog)
        finally:
            if self._tlog_inbound:
                self._record_inbound()

    def _dispatch(self, messages: list[Message], t: float, tlog: bool) -> None:
        stats = self.stats
        if tlog:  # all of the read first: a setpoint a subscriber sends follows them all
            pending = self._tlog_inbound
            for msg in messages:
                if msg.get_type() != "BAD_DATA":
                    pending.append(msg)
        for msg in messages:
            msg_type = msg.get_type()
            if msg_type == "BAD_DATA":
                self._count_bad(msg)
                continue
            stats.packets_in += 1
            self._check_sequence(msg)
            if self._filters and not all(accept(msg) for accept in self._filters):
                stats.filtered += 1
                continue
            if msg_type == "HEARTBEAT":
                self._on_heartbeat(msg, t)
            self._latest[msg_type] = (msg, t)
            for callback in self._subscribers.get(msg_type, ()):
                self._call(callback, msg, t)
            for callback in self._subscribers.get(ALL_MESSAGES, ()):
                self._call(callback, msg, t)

    def _record_inbound(self) -> None:
        """Writes the received messages that wait for the tlog, stamped with their arrival.

        They are written after their subscribers ran, so that recording a telemetry sample
        never delays the setpoint it triggers; a setpoint sent meanwhile writes them first
        (:meth:`send`), every message of its read (a PX4 datagram carries several), and
        the file keeps the order of the wire, its timestamps never going back.
        """
        assert self._tlog is not None
        pending, self._tlog_inbound = self._tlog_inbound, []
        wall_us, tlog = self._tlog_inbound_us, self._tlog
        for msg in pending:
            tlog(wall_us, bytes(msg.get_msgbuf()))

    def _count_bad(self, msg: Message) -> None:
        """A signature rejection is not a parse error: count it apart (``bad_signatures``)."""
        if getattr(msg, "reason", "") != "Invalid signature":
            self.stats.parse_errors += 1
        elif is_signed_frame(msg.data):
            self.stats.bad_signatures += 1
        else:
            self.stats.unsigned_rejected += 1
            if is_mavlink1_frame(msg.data):
                self.stats.mavlink1_rejected += 1

    def signing_hint(self) -> str:
        """Why the peer may not hear us or we not hear it, from the signing counters ("")."""
        stats = self.stats
        if stats.bad_signatures:
            return (
                f"{stats.bad_signatures} messages with a wrong signature were rejected: "
                "--signing-key does not match the autopilot's key"
            )
        if stats.mavlink1_rejected:
            return (
                f"{stats.mavlink1_rejected} MAVLink 1 messages were rejected: MAVLink 1 "
                "cannot be signed; set the autopilot's link to MAVLink 2 (ArduPilot "
                "SERIALn_PROTOCOL 2, PX4 MAV_PROTO_VER 2) or fly without --signing-key"
            )
        if stats.unsigned_rejected:
            return (
                f"{stats.unsigned_rejected} unsigned messages were rejected: the autopilot "
                "does not sign; give it the same key (MAVProxy: signing setup) or fly "
                "without --signing-key"
            )
        if stats.signed_heartbeats and not self.codec.signing:
            return (
                "the autopilot signs its messages (MAVLink 2 signing) and may ignore "
                "unsigned ones: pass --signing-key FILE with its key"
            )
        return ""

    def unanswered_hint(self) -> str:
        """Why an ArduPilot may answer nothing mavdq sends while its HEARTBEATs arrive ("" once
        it answered, with a signing problem, which :meth:`signing_hint` names, or when the
        target is no ArduPilot).

        A link that carries nothing to the autopilot looks the same from here as an
        ArduPilot with SYSID_ENFORCE 1 (4.7: MAV_OPTIONS bit 0): that one drops every packet
        from a system neither its ground station's (SYSID_MYGCS; 4.7: MAV_GCS_SYSID) nor its
        own, and says nothing back (GCS_Common.cpp GCS_MAVLINK::accept_packet).
        """
        target = self._target
        if (
            self.answered
            or target is None
            or target.autopilot != mavlink.MAV_AUTOPILOT_ARDUPILOTMEGA
            or self.signing_hint()
        ):
            return ""
        system = self.codec.mav.srcSystem
        return (
            "nothing mavdq sent was answered: either the link does not carry it to the "
            "autopilot (udpin: it must send to mavdq's port; serial: TX/RX and baud), or "
            "ArduPilot drops it: with SYSID_ENFORCE 1 (MAV_OPTIONS bit 0 from 4.7) it takes "
            f"packets only from SYSID_MYGCS (MAV_GCS_SYSID from 4.7) and its own system id, "
            f"and mavdq is system {system}: pass --source-system with one of them"
        )

    @property
    def beats_as_ground_station(self) -> bool:
        """mavdq's HEARTBEAT says MAV_TYPE_GCS (:func:`heartbeat_type`)."""
        return bool(self._gcs_heartbeat.type == mavlink.MAV_TYPE_GCS)

    def ground_stations(self) -> list[tuple[int, int]]:
        """The (system, component) of every other member whose HEARTBEAT says MAV_TYPE_GCS."""
        mav = self.codec.mav
        ours = (mav.srcSystem, mav.srcComponent)
        return sorted(source for source in self._ground_stations if source != ours)

    def _on_command_ack(self, msg: Message, _t: float) -> None:
        mav = self.codec.mav
        if msg.target_system in (0, mav.srcSystem) and msg.target_component in (
            0,
            mav.srcComponent,
        ):
            self.answered = True

    def _on_param_value(self, msg: Message, _t: float) -> None:
        # Broadcast, so it may answer another member; a false "answered" only costs the
        # hint, where a false hint would send the user after the wrong cause.
        if self.from_target(msg):
            self.answered = True

    def _call(self, callback: MessageCallback, msg: Message, t: float) -> None:
        try:
            callback(msg, t)
        except Exception:
            # One faulty subscriber must not starve the others of telemetry.
            self.stats.callback_errors += 1
            log.exception("subscriber %r failed on %s", callback, msg.get_type())

    def _check_sequence(self, msg: Message) -> None:
        key = (msg.get_srcSystem(), msg.get_srcComponent())
        heard = self._packets_from
        heard[key] = heard.get(key, 0) + 1
        seq = msg.get_seq()
        last = self._last_seq.get(key)
        if last is None:
            self._last_seq[key] = seq
            return
        gap = (seq - last - 1) & 0xFF
        if gap == 0xFF:  # same sequence number again
            self.stats.seq_duplicates += 1
        elif gap >= SEQ_REORDER_WINDOW:
            # Behind the newest seen rather than 200+ ahead: a late (reordered) packet,
            # not a burst of drops; the newest sequence number stays the reference.
            self.stats.seq_reordered += 1
            return
        else:
            self.stats.seq_drops += gap
        self._last_seq[key] = seq

    # --- target ------------------------------------------------------------------

    def _on_heartbeat(self, msg: Message, t: float) -> None:
        source = (msg.get_srcSystem(), msg.get_srcComponent())
        if not is_vehicle_heartbeat(msg):
            # a GCS, a camera, a companion computer: not something to fly
            if msg.type == mavlink.MAV_TYPE_GCS:
                self._ground_stations.add(source)
            return
        if self._target is None:
            if self._sysid is not None and source[0] != self._sysid:
                return
            self._target = Target(source[0], source[1], msg.autopilot, msg.type)
            self._target_heard.set()
            log.info("%s: target system %d component %d", self.name, *source)
        if source == (self._target.system, self._target.component):
            self._target_heartbeat = (msg, t)
            if not self.codec.signing and msg._header.incompat_flags & mavlink.MAVLINK_IFLAG_SIGNED:
                self.stats.signed_heartbeats += 1

    @property
    def target(self) -> Target | None:
        return self._target

    def require_target(self) -> Target:
        """The target, or a ``LinkError`` saying none has been heard."""
        if self._target is None:
            raise LinkError(f"{self.name}: no autopilot heard yet; wait for its HEARTBEAT first")
        return self._target

    def from_target(self, msg: Message) -> bool:
        """Sent by the target itself: its system and its component (a camera, a gimbal
        or a companion computer may share the vehicle's system id)."""
        target = self._target
        return (
            target is not None
            and msg.get_srcSystem() == target.system
            and msg.get_srcComponent() == target.component
        )

    def packets_from(self, system: int, component: int) -> int:
        """Packets received from one source (before the inbound filters): whether the
        autopilot itself is still heard, while other members of the link may still be."""
        return self._packets_from.get((system, component), 0)

    def is_target_heartbeat(self, msg: Message) -> bool:
        """The target autopilot's own HEARTBEAT (:func:`is_vehicle_heartbeat`, from it)."""
        return self.from_target(msg) and is_vehicle_heartbeat(msg)

    @property
    def target_heartbeat(self) -> tuple[Message, float] | None:
        """The target's newest HEARTBEAT and its arrival time (link-loss checks use its age)."""
        return self._target_heartbeat

    async def wait_target(self, timeout: float | None = None) -> Target:
        """The target autopilot, waiting up to ``timeout`` s (default: the config's)."""
        limit = self.settings.target_timeout_s if timeout is None else timeout
        try:
            await asyncio.wait_for(self._target_heard.wait(), limit)
        except TimeoutError:
            which = f" with system id {self._sysid}" if self._sysid is not None else ""
            why = self.signing_hint() or (
                "is the autopilot/SITL running and sending to this address?"
            )
            raise LinkError(
                f"{self.name}: no autopilot HEARTBEAT{which} within {limit:g} s — {why}"
            ) from None
        return self.require_target()


async def connect(
    url: str,
    settings: LinkSettings,
    *,
    baud: int | None = None,
    sysid: int | None = None,
    tlog: TlogSink | None = None,
    codec: MavlinkCodec | None = None,
) -> MavlinkEndpoint:
    """Open ``url`` (DESIGN §6) and start an endpoint with its GCS heartbeat running."""
    transport = await open_transport(parse_connection(url, baud), settings.connect_timeout_s)
    endpoint = MavlinkEndpoint(transport, settings, name=url, sysid=sysid, tlog=tlog, codec=codec)
    endpoint.start()
    return endpoint
