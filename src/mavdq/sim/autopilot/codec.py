"""The autopilot side's MAVLink 2 encoder/decoder (srcSystem 1, srcComponent 1).

The dialect is pymavlink's ``all`` (common + ardupilotmega + development), the same one
mavdq's client link uses, so PX4's ``CURRENT_MODE`` and ArduPilot's extensions both
encode. Signing plugs in here and nowhere else: pass a ``SigningSetup``.

Speed (the lockstep benchmark, benchmarks/bench_sim.py): the mock frames every packet
itself (struct + a C-speed CRC) instead of pymavlink's ``pack``; the bytes are identical
(tests/sim/test_autopilot_codec.py). The streamed hot messages skip the pymavlink
message object too: ``encode_values`` frames a :class:`FramePlan` straight from field
values, header and payload in one ``struct`` call. Inbound, the hot SET_ATTITUDE_TARGET
is unpacked directly when it arrives as one whole unsigned frame; everything else goes
through pymavlink's parser. With signing on, pymavlink does all, its received signatures
checked as PX4 and ArduPilot check them (:class:`~mavdq.link.signing.VerifyingMAVLink`).
"""

from __future__ import annotations

import operator
import struct
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any, NamedTuple, Protocol

from pymavlink.dialects.v20 import all as mavlink

from mavdq.link.codec import crc_mcrf4xx, parse_stream
from mavdq.link.signing import VerifyingMAVLink, is_signed_frame

if TYPE_CHECKING:
    from mavdq.link.endpoint import Message

AUTOPILOT_SYSTEM_ID = 1
SIGNING_EPOCH_S = 1420070400.0  # 2015-01-01 00:00 UTC (mavlink.io/en/guide/message_signing.html)
AUTOPILOT_COMPONENT_ID = mavlink.MAV_COMP_ID_AUTOPILOT1

_MAGIC_V2 = 0xFD
_HEADER = struct.Struct("<BBBBBBBHB")
_CRC = struct.Struct("<H")


@dataclass(frozen=True, slots=True)
class SigningSetup:
    """MAVLink 2 signing for the autopilot's link: secret, link id, policy."""

    secret: bytes
    link_id: int = 0
    accept_unsigned: bool = False
    # 10 µs units since 2015-01-01 (mavlink.io message_signing); the caller supplies it,
    # since the sans-IO core never reads the wall clock.
    initial_timestamp: int = 0
    wall_clock: Callable[[], float] | None = None
    """UNIX seconds; when given, outgoing timestamps keep up with it (pymavlink alone adds
    only 1 per packet, and a client that joins a minute later rejects older ones)"""


class MessageClass(Protocol):
    """A pymavlink message class, as much of it as framing needs (pymavlink has no types)."""

    __name__: str
    id: int
    crc_extra: int
    fieldnames: list[str]
    ordered_fieldnames: list[str]
    array_lengths: list[int]
    native_format: bytearray
    unpacker: struct.Struct

    def __call__(self, *values: Any) -> Any: ...


@dataclass(frozen=True, slots=True)
class _Plan:
    """How to turn one message class into payload bytes, in wire order."""

    packer: struct.Struct
    values: Callable[[Any], tuple[Any, ...]]
    crc_extra: bytes
    msg_id: int


def _plan_for(cls: MessageClass) -> _Plan:
    names = list(cls.ordered_fieldnames)
    arrays = list(cls.array_lengths)
    codes = bytes(cls.native_format)[1:]  # one type code per field
    # pymavlink keeps char[] fields' bytes in ``_<name>_raw`` (``name`` is the decoded str)
    names = [f"_{n}_raw" if code == ord("c") else n for n, code in zip(names, codes, strict=True)]
    getter = operator.attrgetter(*names)
    expand = [n > 0 and code != ord("c") for n, code in zip(arrays, codes, strict=True)]
    if not any(expand):
        values: Callable[[Any], tuple[Any, ...]] = (
            (lambda m: (getter(m),)) if len(names) == 1 else getter
        )
    else:

        def values(m: Any) -> tuple[Any, ...]:
            raw = getter(m) if len(names) > 1 else (getter(m),)
            out: list[Any] = []
            for value, flat in zip(raw, expand, strict=True):
                if flat:
                    out.extend(value)
                else:
                    out.append(value)
            return tuple(out)

    return _Plan(cls.unpacker, values, bytes([cls.crc_extra]), cls.id)


_PLANS: dict[type, _Plan] = {}


@dataclass(frozen=True, slots=True)
class FramePlan:
    """A fixed-layout message framed in one ``struct`` call, header and payload together.

    Only for messages whose constructor order is their wire order and that have no
    arrays or strings (ATTITUDE, LOCAL_POSITION_NED: a uint32 then floats), so field
    values go straight from the caller into the frame.
    """

    message: MessageClass
    frame: struct.Struct
    payload_len: int
    msg_id_low: int
    msg_id_high: int
    crc_extra: bytes

    @classmethod
    def for_message(cls, message: MessageClass) -> FramePlan:
        names = list(message.ordered_fieldnames)
        if names != list(message.fieldnames) or any(message.array_lengths):
            raise ValueError(f"{message.__name__}: wire order differs or has arrays")
        payload = message.unpacker
        msg_id = message.id
        return cls(
            message,
            struct.Struct(_HEADER.format + payload.format.lstrip("<")),
            payload.size,
            msg_id & 0xFFFF,
            msg_id >> 16,
            bytes([message.crc_extra]),
        )


# SET_ATTITUDE_TARGET wire layout (common.xml): time_boot_ms, q[4], rates, thrust,
# target_system, target_component, type_mask; 39 bytes, CRC extra 49.
_SAT = mavlink.MAVLink_set_attitude_target_message
_SAT_ID: int = mavlink.MAVLINK_MSG_ID_SET_ATTITUDE_TARGET
_SAT_LEN = _SAT.unpacker.size
_SAT_CRC_EXTRA = bytes([_SAT.crc_extra])


class FastAttitudeTarget(NamedTuple):
    """SET_ATTITUDE_TARGET unpacked without pymavlink (same attribute names).

    A NamedTuple: a frozen dataclass costs three times more to build, once per setpoint.
    """

    src_system: int
    src_component: int
    time_boot_ms: int
    q: tuple[float, float, float, float]
    body_roll_rate: float
    body_pitch_rate: float
    body_yaw_rate: float
    thrust: float
    target_system: int
    target_component: int
    type_mask: int

    def get_type(self) -> str:
        return "SET_ATTITUDE_TARGET"

    def get_msgId(self) -> int:  # pymavlink's accessor name
        return _SAT_ID

    def get_srcSystem(self) -> int:  # pymavlink's accessor name
        return self.src_system

    def get_srcComponent(self) -> int:  # pymavlink's accessor name
        return self.src_component


class AutopilotCodec:
    """Packs what the autopilot sends and parses what the client sends."""

    def __init__(
        self,
        system_id: int = AUTOPILOT_SYSTEM_ID,
        component_id: int = AUTOPILOT_COMPONENT_ID,
        signing: SigningSetup | None = None,
    ) -> None:
        self.mav = VerifyingMAVLink(None, srcSystem=system_id, srcComponent=component_id)
        self.mav.robust_parsing = True  # garbage is skipped, never an exception
        self.system_id = system_id
        self.component_id = component_id
        self.signed = signing is not None
        self.unsigned_rejected = 0
        self.bad_signatures = 0
        self._wall_clock = signing.wall_clock if signing is not None else None
        if signing is not None:
            self._enable_signing(signing)

    def _enable_signing(self, setup: SigningSetup) -> None:
        if len(setup.secret) != 32:
            raise ValueError(f"a MAVLink 2 signing key has 32 bytes, got {len(setup.secret)}")
        signing = self.mav.signing
        signing.secret_key = setup.secret
        signing.link_id = setup.link_id
        signing.sign_outgoing = True
        signing.timestamp = setup.initial_timestamp
        signing.allow_unsigned_callback = (
            (lambda _mav, _msgid: True) if setup.accept_unsigned else None
        )

    def _count_rejections(self, messages: list[Message]) -> list[Message]:
        for msg in messages:
            if msg.get_type() == "BAD_DATA" and msg.reason == "Invalid signature":
                if is_signed_frame(msg.data):
                    self.bad_signatures += 1
                else:
                    self.unsigned_rejected += 1
        return messages

    def encode(self, msg: Message) -> bytes:
        """One MAVLink 2 frame; the sequence number advances here (``pack`` does not)."""
        mav = self.mav
        if self.signed:
            return self._signed(msg)
        cls: Any = type(msg)  # a pymavlink message class: a MessageClass
        plan = _PLANS.get(cls)
        if plan is None:
            plan = _PLANS[cls] = _plan_for(cls)
        payload = plan.packer.pack(*plan.values(msg)).rstrip(b"\0") or b"\0"
        msg_id = plan.msg_id
        seq = mav.seq
        mav.seq = (seq + 1) & 0xFF
        body = (
            _HEADER.pack(
                _MAGIC_V2,
                len(payload),
                0,
                0,
                seq,
                self.system_id,
                self.component_id,
                msg_id & 0xFFFF,
                msg_id >> 16,
            )
            + payload
        )
        return body + _CRC.pack(crc_mcrf4xx(body[1:] + plan.crc_extra))

    def encode_values(self, plan: FramePlan, values: tuple[Any, ...]) -> bytes:
        """``encode(plan.message(*values))`` without building the pymavlink message.

        ``values`` in the message's constructor order (which a :class:`FramePlan`
        guarantees is its wire order). Same bytes as :meth:`encode`.
        """
        if self.signed:
            return self._signed(plan.message(*values))
        mav = self.mav
        seq = mav.seq
        mav.seq = (seq + 1) & 0xFF
        body = plan.frame.pack(
            _MAGIC_V2,
            plan.payload_len,
            0,
            0,
            seq,
            self.system_id,
            self.component_id,
            plan.msg_id_low,
            plan.msg_id_high,
            *values,
        )
        if body[-1] == 0:  # MAVLink 2 drops the payload's trailing zero bytes
            payload = body[10:].rstrip(b"\0") or b"\0"
            body = bytes([_MAGIC_V2, len(payload)]) + body[2:10] + payload
        return body + _CRC.pack(crc_mcrf4xx(body[1:] + plan.crc_extra))

    def _signed(self, msg: Message) -> bytes:
        mav = self.mav
        if self._wall_clock is not None:
            stamp = int((self._wall_clock() - SIGNING_EPOCH_S) * 100_000)
            mav.signing.timestamp = max(mav.signing.timestamp, stamp)
        data: bytes = msg.pack(mav)
        mav.seq = (mav.seq + 1) & 0xFF
        return data

    def decode(self, data: bytes) -> Sequence[FastAttitudeTarget | Message]:
        """Every complete message in ``data``; a partial frame waits for the next call."""
        fast = self.attitude_target(data)
        return [fast] if fast is not None else self.parse(data)

    def parse(self, data: bytes) -> list[Message]:
        """``decode`` without the SET_ATTITUDE_TARGET fast path (pymavlink's parser)."""
        if not self.signed:
            return parse_stream(self.mav, data)
        return self._count_rejections(parse_stream(self.mav, data))

    def attitude_target(self, data: bytes) -> FastAttitudeTarget | None:
        """``data`` as one whole, unsigned, CRC-valid SET_ATTITUDE_TARGET, else None.

        None means "not that": ``decode`` then parses it as anything else.
        """
        if self.signed or len(data) <= 12 or data[0] != _MAGIC_V2:
            return None
        return self._fast_attitude_target(data)

    def _fast_attitude_target(self, data: bytes) -> FastAttitudeTarget | None:
        """A whole, unsigned, CRC-valid SET_ATTITUDE_TARGET frame, else None."""
        length = data[1]
        mav = self.mav
        if (
            data[2] != 0
            or len(data) != length + 12
            or (data[7] | (data[8] << 8) | (data[9] << 16)) != _SAT_ID
            or len(mav.buf) != mav.buf_index  # pymavlink's buf_len(): mid-frame bytes wait
        ):
            return None
        end = 10 + length
        if crc_mcrf4xx(data[1:end] + _SAT_CRC_EXTRA) != data[end] | (data[end + 1] << 8):
            return None
        if length == _SAT_LEN:
            fields = _SAT.unpacker.unpack_from(data, 10)
        else:  # MAVLink 2 truncated the payload's trailing zeros
            fields = _SAT.unpacker.unpack(data[10:end].ljust(_SAT_LEN, b"\0"))
        t, w, x, y, z, p, q, r, thrust, tsys, tcomp, mask = fields
        return FastAttitudeTarget(
            data[5], data[6], t, (w, x, y, z), p, q, r, thrust, tsys, tcomp, mask
        )
