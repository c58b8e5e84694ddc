"""MAVLink 2 framing: the one place where the parser, the encoder and signing are set up.

The dialect is pymavlink's ``all`` (ardupilotmega + development, so PX4's
``CURRENT_MODE`` decodes too). Import ``mavlink`` from here for message classes and
constants, so every part of mavdq speaks the same dialect.

Whole frames skip pymavlink's generic paths, with the same result
(tests/link/test_codec_hot_path.py): a message that arrives as one whole unsigned
MAVLink 2 datagram (ATTITUDE and LOCAL_POSITION_NED every tick, and the streams an
autopilot sends beside them: PX4's ATTITUDE_QUATERNION and GLOBAL_POSITION_INT at
50 Hz) is unpacked by one ``struct`` call instead of by the byte-by-byte parser, and
SET_ATTITUDE_TARGET is framed by one ``struct`` call. In a real-time flight on a loaded
machine the generic paths took about 60 µs per sample and 30 µs per setpoint, all of it
between a telemetry datagram and the setpoint answering it. Partial frames, MAVLink 1,
bad CRCs, unknown ids, and everything once signing is on go through pymavlink.
"""

from __future__ import annotations

import binascii
import struct
from collections.abc import Callable
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

from pymavlink.dialects.v20 import all as mavlink

from mavdq.config.link_schema import GCS_COMPONENT_ID, GCS_SYSTEM_ID
from mavdq.link.signing import VerifyingMAVLink, accept_unsigned, signing_timestamp

if TYPE_CHECKING:
    from mavdq.link.endpoint import Message

__all__ = [
    "GCS_COMPONENT_ID",
    "GCS_SYSTEM_ID",
    "MavlinkCodec",
    "SigningKey",
    "crc_mcrf4xx",
    "mavlink",
    "parse_stream",
]


_HEADER_V2 = struct.Struct("<BBBBBBBHB")
_CRC = struct.Struct("<H")
_V2_FRAMING = 12
"""a MAVLink 2 frame's header (10 bytes) and CRC (2) around its payload"""

_REVERSED_BITS = bytes(int(f"{i:08b}"[::-1], 2) for i in range(256))


def _crc_mcrf4xx_binascii(data: bytes) -> int:
    """CRC-16/MCRF4XX (MAVLink's X.25 CRC) at C speed from the standard library.

    MCRF4XX is CRC-CCITT with reflected input and output; ``binascii.crc_hqx`` is the
    unreflected one, so reflect every byte going in and the 16-bit result coming out.
    """
    crc = binascii.crc_hqx(bytes(data).translate(_REVERSED_BITS), 0xFFFF)
    return (_REVERSED_BITS[crc & 0xFF] << 8) | _REVERSED_BITS[crc >> 8]


_fastcrc_mcrf4xx: Callable[[bytes], int] | None
try:  # pymavlink (>= 2.4.4x) depends on fastcrc and uses the same function
    from fastcrc.crc16 import mcrf4xx as _fastcrc_mcrf4xx
except ImportError:  # pragma: no cover - older pymavlink without fastcrc
    _fastcrc_mcrf4xx = None

crc_mcrf4xx: Callable[[bytes], int] = _fastcrc_mcrf4xx or _crc_mcrf4xx_binascii
"""CRC-16/MCRF4XX of a bytes-like object: fastcrc's (3x cheaper) when installed."""


@dataclass(frozen=True, slots=True)
class _Layout:
    """How pymavlink's ``decode`` turns a class's unpacked wire tuple into its constructor's
    arguments: per field in constructor order, where it starts in the tuple and how many
    elements it has (an array becomes a list, a char array stays one ``bytes``)."""

    cls: Any
    crc_extra: bytes
    fields: tuple[tuple[int, int], ...]
    """(start, length) per constructor argument"""
    identity: bool
    """no arrays and wire order = constructor order: the tuple is the argument list"""
    chars: tuple[int, ...]
    """constructor arguments that are char fields (their NULs are stripped)"""


def _layout(cls: Any) -> _Layout:
    lengths = list(cls.lengths)
    starts = [sum(lengths[:i]) for i in range(len(lengths))]
    fields = tuple((starts[order], lengths[order]) for order in cls.orders)
    identity = all(n == 1 for n in lengths) and list(cls.orders) == list(range(len(lengths)))
    chars = tuple(i for i, kind in enumerate(cls.fieldtypes) if kind == "char")
    return _Layout(cls, bytes([cls.crc_extra]), fields, identity, chars)


_LAYOUTS: dict[int, _Layout] = {}
"""message id → how to build it from a whole frame, made when the id first arrives (all of
the dialect's at import took 20 ms of every command's start-up)"""
_RATE_TARGET = mavlink.MAVLink_set_attitude_target_message
_RATE_TARGET_CRC_EXTRA = bytes([_RATE_TARGET.crc_extra])


@dataclass(frozen=True, slots=True)
class SigningKey:
    """A 32-byte MAVLink 2 signing secret and the link id we sign with."""

    secret: bytes
    link_id: int = 0

    def __post_init__(self) -> None:
        if len(self.secret) != 32:
            raise ValueError(f"a MAVLink 2 signing key has 32 bytes, got {len(self.secret)}")
        if not 0 <= self.link_id <= 255:
            raise ValueError(f"link_id must be 0..255, got {self.link_id}")


class MavlinkCodec:
    """Bytes to messages and messages to bytes, with pymavlink doing the framing.

    Encoding packs the message once (``msg.pack``, or the setpoint's own framing) and
    hands back the raw bytes; the sequence number advances here, so it counts exactly
    the packets we produced.
    """

    def __init__(
        self,
        src_system: int = GCS_SYSTEM_ID,
        src_component: int = GCS_COMPONENT_ID,
        signing: SigningKey | None = None,
    ) -> None:
        self.mav = VerifyingMAVLink(file=None, srcSystem=src_system, srcComponent=src_component)
        self.mav.robust_parsing = True  # garbage becomes BAD_DATA, never an exception
        if signing is not None:
            self._enable_signing(signing)

    def _enable_signing(self, key: SigningKey) -> None:
        signing = self.mav.signing
        signing.secret_key = key.secret
        signing.link_id = key.link_id
        signing.sign_outgoing = True
        signing.timestamp = signing_timestamp()
        # Unsigned packets are rejected as BAD_DATA, except what radios inject (RADIO_STATUS).
        signing.allow_unsigned_callback = accept_unsigned

    @property
    def signing(self) -> bool:
        signs: bool = self.mav.signing.sign_outgoing
        return signs

    def encode(self, msg: Message) -> bytes:
        signing = self.mav.signing
        if signing.sign_outgoing:
            # pymavlink only adds 1 per packet; keep up with the wall clock, or after a
            # minute a peer that joins late rejects our timestamps as too old.
            signing.timestamp = max(signing.timestamp, signing_timestamp())
            data = msg.pack(self.mav)
        elif type(msg) is _RATE_TARGET:
            data = _pack_rate_target(self.mav, msg)
        else:
            data = msg.pack(self.mav)
        self.mav.seq = (self.mav.seq + 1) % 256
        return data

    def decode(self, data: bytes) -> list[Message]:
        """Every complete packet in ``data`` (partial ones wait for the next call)."""
        mav = self.mav
        if not mav.buf and mav.signing.secret_key is None:
            msg = _decode_hot(mav, data)
            if msg is not None:
                return [msg]
        return parse_stream(mav, data)


def _decode_hot(mav: mavlink.MAVLink, data: bytes) -> Message | None:
    """``data`` as one whole unsigned MAVLink 2 frame of a known message, built as
    pymavlink's ``decode`` builds it, or None: anything else, and a bad CRC, is left to
    the parser."""
    size = len(data)
    if size < _V2_FRAMING or data[0] != 0xFD or data[2] != 0 or size != data[1] + _V2_FRAMING:
        return None
    msg_id = data[7] | data[8] << 8 | data[9] << 16
    layout = _LAYOUTS.get(msg_id)
    if layout is None:
        known = mavlink.mavlink_map.get(msg_id)
        if known is None:
            return None
        layout = _LAYOUTS[msg_id] = _layout(known)
    cls = layout.cls
    crc = data[-2] | data[-1] << 8
    if crc_mcrf4xx(data[1:-2] + layout.crc_extra) != crc:
        return None
    _, mlen, incompat, compat, seq, system, component, id_low, id_high = _HEADER_V2.unpack_from(
        data
    )
    unpacker = cls.unpacker
    payload = data[10:-2]
    if mlen < unpacker.size:  # MAVLink 2 drops trailing zero bytes
        payload += bytes(unpacker.size - mlen)
    wire = unpacker.unpack_from(payload)
    if layout.identity and not layout.chars:
        msg = cls(*wire)
    else:
        args: list[Any] = [
            wire[start]
            if n == 1 or isinstance(wire[start], bytes)
            else list(wire[start : start + n])
            for start, n in layout.fields
        ]
        for i in layout.chars:
            if isinstance(args[i], bytes):
                args[i] = args[i].rstrip(b"\x00")
        msg = cls(*args)
    msgbuf = bytearray(data)
    msg._signed = False
    msg._msgbuf = msgbuf
    msg._payload = msgbuf[6:-2]  # sic: pymavlink's own slice
    msg._crc = crc
    msg._header = mavlink.MAVLink_header(
        id_low | id_high << 16, incompat, compat, mlen, seq, system, component
    )
    mav.total_bytes_received += size
    mav.total_packets_received += 1
    decoded: Message = msg
    return decoded


def _pack_rate_target(mav: mavlink.MAVLink, msg: Any) -> bytes:
    """``msg.pack(mav)`` of an unsigned SET_ATTITUDE_TARGET: the same bytes, and the same
    ``_header``, ``_payload``, ``_msgbuf`` and ``_crc`` left on the message."""
    q = msg.q
    full: bytes = _RATE_TARGET.unpacker.pack(
        msg.time_boot_ms,
        q[0],
        q[1],
        q[2],
        q[3],
        msg.body_roll_rate,
        msg.body_pitch_rate,
        msg.body_yaw_rate,
        msg.thrust,
        msg.target_system,
        msg.target_component,
        msg.type_mask,
    )
    payload = full.rstrip(b"\0") or full[:1]  # MAVLink 2 drops trailing zeros, keeps one byte
    msg_id = _RATE_TARGET.id
    seq, system, component = mav.seq, mav.srcSystem, mav.srcComponent
    framed = (
        _HEADER_V2.pack(
            0xFD, len(payload), 0, 0, seq, system, component, msg_id & 0xFFFF, msg_id >> 16
        )
        + payload
    )
    crc = crc_mcrf4xx(framed[1:] + _RATE_TARGET_CRC_EXTRA)
    data = framed + _CRC.pack(crc)
    msg._payload = payload
    msg._header = mavlink.MAVLink_header(msg_id, 0, 0, len(payload), seq, system, component)
    msg._msgbuf = bytearray(data)
    msg._crc = crc
    return data


def decode_frame(mav: mavlink.MAVLink, frame: bytes) -> Message | None:
    """One whole frame (a tlog record's packet) as its message; None when it is not a
    valid message of the dialect (a bad CRC, an unknown id). The hot path, else
    pymavlink's own ``decode`` (MAVLink 1, signed frames: their signature unchecked)."""
    msg = _decode_hot(mav, frame)
    if msg is not None:
        return msg
    try:
        decoded: Message = mav.decode(bytearray(frame))
    except (mavlink.MAVError, struct.error, ValueError, IndexError):  # whatever it finds wrong
        return None
    return decoded


def parse_stream(mav: mavlink.MAVLink, data: bytes) -> list[Message]:
    """``mav.parse_buffer(data)`` for a stream, without keeping what it has parsed.

    pymavlink frees what it parsed only when a read ends on a packet boundary; a serial
    or TCP stream whose reads never do would keep every byte it ever received (found by
    tests/safety/test_fuzz_link.py). Only the unparsed tail is kept.
    """
    messages = mav.parse_buffer(data) or []
    if mav.buf_index:
        del mav.buf[: mav.buf_index]
        mav.buf_index = 0
    return messages
