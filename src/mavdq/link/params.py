"""Parameter get/set over ``PARAM_REQUEST_READ`` / ``PARAM_SET`` → ``PARAM_VALUE``.

``PARAM_VALUE.param_value`` is a 4-byte float field, and the two autopilots put
integers into it differently:

* PX4 copies the integer's bytes into it (``memcpy`` in ``send_param``) and, on
  ``PARAM_SET``, takes the bytes back only when ``param_type`` matches the
  parameter's own type (INT32 or REAL32), otherwise it ignores the request
  without a reply. PX4 src/modules/mavlink/mavlink_parameters.cpp.
* ArduPilot converts numerically (``cast_to_float``; ``user_set_value`` casts the
  float back to the parameter's type). libraries/GCS_MAVLink/GCS_Param.cpp.

So a set reads the parameter first when its type is unknown, and decoding of a
bytewise value works on the packet's raw payload bytes, not on a float copy.
"""

from __future__ import annotations

import enum
import math
import struct
from collections.abc import Callable
from dataclasses import dataclass

from mavdq.link.codec import mavlink
from mavdq.link.endpoint import MavlinkEndpoint, Message, Target
from mavdq.link.errors import ParamError
from mavdq.link.requests import ask_until_answered
from mavdq.link.settings import ParamSettings

_MAX_NAME = 16
_FLOAT = struct.Struct("<f")
# MAV_PARAM_TYPE -> (struct format of the integer, lowest, highest)
_INT_TYPES: dict[int, tuple[str, int, int]] = {
    mavlink.MAV_PARAM_TYPE_UINT8: ("<B", 0, 2**8 - 1),
    mavlink.MAV_PARAM_TYPE_INT8: ("<b", -(2**7), 2**7 - 1),
    mavlink.MAV_PARAM_TYPE_UINT16: ("<H", 0, 2**16 - 1),
    mavlink.MAV_PARAM_TYPE_INT16: ("<h", -(2**15), 2**15 - 1),
    mavlink.MAV_PARAM_TYPE_UINT32: ("<I", 0, 2**32 - 1),
    mavlink.MAV_PARAM_TYPE_INT32: ("<i", -(2**31), 2**31 - 1),
}
_FLOAT_EXACT_INT = 2**24  # every integer up to this is exact in a float32


class ParamEncoding(enum.Enum):
    """How integers travel in the float field (MAV_PROTOCOL_CAPABILITY_PARAM_ENCODE_*)."""

    BYTEWISE = "bytewise"  # PX4
    C_CAST = "c_cast"  # ArduPilot


@dataclass(frozen=True, slots=True)
class ParamValue:
    name: str
    value: float | int
    param_type: int  # MAV_PARAM_TYPE_*


def _type_name(param_type: int) -> str:
    entry = mavlink.enums["MAV_PARAM_TYPE"].get(param_type)
    return entry.name if entry is not None else f"MAV_PARAM_TYPE {param_type}"


def decode_value(raw: bytes, param_type: int, encoding: ParamEncoding) -> float | int:
    """The parameter's value from the 4 raw bytes of ``param_value``."""
    as_float = float(_FLOAT.unpack(raw)[0])
    if param_type == mavlink.MAV_PARAM_TYPE_REAL32:
        return as_float
    if param_type not in _INT_TYPES:
        raise ParamError(f"{_type_name(param_type)} does not fit PARAM_VALUE's 4-byte field")
    fmt, _, _ = _INT_TYPES[param_type]
    if encoding is ParamEncoding.BYTEWISE:
        return int(struct.unpack_from(fmt, raw)[0])
    if not math.isfinite(as_float):
        raise ParamError(f"integer parameter sent as {as_float}")
    return round(as_float)


def encode_value(name: str, value: float, param_type: int, encoding: ParamEncoding) -> float:
    """The float to put in ``PARAM_SET.param_value`` for ``value`` of ``param_type``."""
    if param_type == mavlink.MAV_PARAM_TYPE_REAL32:
        if not math.isfinite(value):
            raise ParamError(f"{name}: refusing to set a non-finite value {value}")
        return float(value)
    if param_type not in _INT_TYPES:
        raise ParamError(f"{name}: {_type_name(param_type)} does not fit PARAM_SET's 4-byte field")
    fmt, lowest, highest = _INT_TYPES[param_type]
    if not float(value).is_integer() or not lowest <= value <= highest:
        raise ParamError(f"{name}: {value} is not a {_type_name(param_type)} value")
    integer = int(value)
    if encoding is ParamEncoding.C_CAST:
        if abs(integer) > _FLOAT_EXACT_INT:
            raise ParamError(f"{name}: {integer} cannot travel exactly as a float")
        return float(integer)
    raw = struct.pack(fmt, integer).ljust(4, b"\0")
    as_float: float
    (as_float,) = _FLOAT.unpack(raw)
    if _FLOAT.pack(as_float) != raw:
        # A signalling-NaN bit pattern: pymavlink's float packing would alter it.
        raise ParamError(f"{name}: {integer} cannot travel bytewise through pymavlink")
    return float(as_float)


def raw_param_bytes(msg: Message) -> bytes:
    """The 4 bytes of ``param_value`` as they were on the wire (first payload field)."""
    buf = bytes(msg.get_msgbuf())
    header = 10 if buf[0] == mavlink.PROTOCOL_MARKER_V2 else 6
    return buf[header : header + 4].ljust(4, b"\0")  # MAVLink 2 may trim trailing zeros


def _same(a: float | int, b: float | int, param_type: int) -> bool:
    if param_type == mavlink.MAV_PARAM_TYPE_REAL32:
        return _FLOAT.pack(float(a)) == _FLOAT.pack(float(b))  # compare at float32
    return a == b


class ParamClient:
    """Reads and writes the target's parameters with the autopilot's encoding."""

    def __init__(
        self, endpoint: MavlinkEndpoint, settings: ParamSettings, encoding: ParamEncoding
    ) -> None:
        self.endpoint = endpoint
        self.settings = settings
        self.encoding = encoding

    async def get(self, name: str) -> ParamValue:
        target = self._check(name)
        request = mavlink.MAVLink_param_request_read_message(
            target.system, target.component, name.encode("ascii"), -1
        )
        return await self._exchange(name, request, "read")

    async def set(self, name: str, value: float, param_type: int | None = None) -> ParamValue:
        """Set and confirm from the echoed ``PARAM_VALUE``; reads the type first if not given.

        An echo with another value (a late reply to an earlier read, or the autopilot
        keeping its old value) does not end the wait; only the retries running out does.
        """
        target = self._check(name)
        if param_type is None:
            param_type = (await self.get(name)).param_type
        wire = encode_value(name, value, param_type, self.encoding)
        request = mavlink.MAVLink_param_set_message(
            target.system, target.component, name.encode("ascii"), wire, param_type
        )
        return await self._exchange(
            name, request, "set", lambda echoed: _same(echoed.value, value, param_type), value
        )

    def _check(self, name: str) -> Target:
        if not name or len(name) > _MAX_NAME or not name.isascii():
            raise ParamError(f"{name!r}: a parameter name has 1..16 ASCII characters")
        return self.endpoint.require_target()

    async def _exchange(
        self,
        name: str,
        request: Message,
        verb: str,
        wanted: Callable[[ParamValue], bool] | None = None,
        asked: float | None = None,
    ) -> ParamValue:
        target = self.endpoint.require_target()

        def answers(msg: Message) -> bool:  # the autopilot's, not a gimbal's of that name
            return (
                msg.param_id == name
                and msg.get_srcSystem() == target.system
                and msg.get_srcComponent() == target.component
            )

        other: list[ParamValue] = []
        got: list[ParamValue] = []

        def is_answer(reply: Message) -> bool:
            value = decode_value(raw_param_bytes(reply), reply.param_type, self.encoding)
            echoed = ParamValue(name, value, reply.param_type)
            if wanted is None or wanted(echoed):
                got.append(echoed)
                return True
            other.append(echoed)
            return False

        attempts = self.settings.retries + 1
        with self.endpoint.queue("PARAM_VALUE", predicate=answers) as replies:
            outcome = await ask_until_answered(
                lambda _attempt: self.endpoint.send(request),
                replies,
                is_answer,
                resend_s=self.settings.timeout_s,
                timeout_s=self.settings.timeout_s * attempts,
                max_attempts=attempts,
                kind=f"PARAM_VALUE ({verb})",
            )
        if got:
            return got[0]
        if other:
            raise ParamError(
                f"{name}: asked for {asked}, system {target.system} kept {other[-1].value}"
            )
        why = self.endpoint.unanswered_hint() or "does this autopilot have it?"
        raise ParamError(
            f"{name}: no PARAM_VALUE from system {target.system} after {outcome.attempts} {verb} "
            f"attempt(s) of {self.settings.timeout_s:g} s — {why}"
        )
