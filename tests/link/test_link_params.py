"""Parameter encoding per autopilot, and get/set against PX4- and ArduPilot-style peers."""

from __future__ import annotations

import math
import struct

import pytest
from link_peer import Linked
from pymavlink.dialects.v20 import all as mavlink

from mavdq.link import LinkSettings, ParamClient, ParamEncoding, ParamError
from mavdq.link.params import decode_value, encode_value

INT32 = mavlink.MAV_PARAM_TYPE_INT32
REAL32 = mavlink.MAV_PARAM_TYPE_REAL32
BYTEWISE = ParamEncoding.BYTEWISE
C_CAST = ParamEncoding.C_CAST


def bits(value: int, fmt: str = "<i") -> bytes:
    return struct.pack(fmt, value).ljust(4, b"\0")


@pytest.mark.parametrize("value", [0, 1, 8, -1, -123456, 2**31 - 1, -(2**31)])
def test_px4_integers_travel_as_their_bytes(value: int) -> None:
    wire = encode_value("X", value, INT32, BYTEWISE)
    assert struct.pack("<f", wire) == bits(value)
    assert decode_value(bits(value), INT32, BYTEWISE) == value


@pytest.mark.parametrize(
    ("param_type", "value", "fmt"),
    [
        (mavlink.MAV_PARAM_TYPE_UINT8, 200, "<B"),
        (mavlink.MAV_PARAM_TYPE_INT8, -5, "<b"),
        (mavlink.MAV_PARAM_TYPE_UINT16, 60000, "<H"),
        (mavlink.MAV_PARAM_TYPE_INT16, -30000, "<h"),
        (mavlink.MAV_PARAM_TYPE_UINT32, 4_000_000_000, "<I"),
    ],
)
def test_bytewise_narrow_types(param_type: int, value: int, fmt: str) -> None:
    assert struct.pack("<f", encode_value("X", value, param_type, BYTEWISE)) == bits(value, fmt)
    assert decode_value(bits(value, fmt), param_type, BYTEWISE) == value


def test_ardupilot_integers_travel_as_numbers() -> None:
    assert encode_value("GUID_OPTIONS", 8, INT32, C_CAST) == 8.0
    assert decode_value(struct.pack("<f", 8.0), INT32, C_CAST) == 8
    assert decode_value(struct.pack("<f", -3.0), mavlink.MAV_PARAM_TYPE_INT8, C_CAST) == -3


def test_floats_are_floats_in_both_encodings() -> None:
    for encoding in ParamEncoding:
        assert encode_value("COM_OF_LOSS_T", 1.5, REAL32, encoding) == 1.5
        assert decode_value(struct.pack("<f", 0.25), REAL32, encoding) == 0.25


@pytest.mark.parametrize(
    ("value", "param_type", "encoding", "says"),
    [
        (300, mavlink.MAV_PARAM_TYPE_UINT8, BYTEWISE, "not a MAV_PARAM_TYPE_UINT8 value"),
        (1.5, INT32, C_CAST, "not a MAV_PARAM_TYPE_INT32 value"),
        (2**25 + 1, INT32, C_CAST, "cannot travel exactly as a float"),
        (0x7F800001, INT32, BYTEWISE, "cannot travel bytewise"),  # a signalling-NaN pattern
        (math.nan, REAL32, BYTEWISE, "non-finite"),
        (1, mavlink.MAV_PARAM_TYPE_REAL64, BYTEWISE, "does not fit"),
    ],
)
def test_values_that_cannot_be_sent_are_refused(
    value: float, param_type: int, encoding: ParamEncoding, says: str
) -> None:
    with pytest.raises(ParamError, match=says):
        encode_value("P", value, param_type, encoding)


async def test_px4_get_and_set_an_integer_bytewise(px4: Linked, settings: LinkSettings) -> None:
    px4.peer.set_param("COM_RCL_EXCEPT", 4, INT32)
    px4.peer.set_param("COM_OF_LOSS_T", 1.0, REAL32)
    params = ParamClient(px4.endpoint, settings.params, BYTEWISE)
    got = await params.get("COM_RCL_EXCEPT")
    assert (got.name, got.value, got.param_type) == ("COM_RCL_EXCEPT", 4, INT32)
    assert (await params.get("COM_OF_LOSS_T")).value == 1.0
    echoed = await params.set("COM_RCL_EXCEPT", 7)  # type read first, then PARAM_SET INT32
    assert echoed.value == 7
    assert px4.peer.param_value("COM_RCL_EXCEPT") == 7
    sent = px4.peer.of_type("PARAM_SET")[-1]
    assert sent.param_type == INT32
    assert struct.pack("<f", sent.param_value) == bits(7)


async def test_px4_ignores_a_set_with_the_wrong_type(px4: Linked, settings: LinkSettings) -> None:
    px4.peer.set_param("COM_OF_LOSS_T", 1.0, REAL32)
    params = ParamClient(px4.endpoint, settings.params, BYTEWISE)
    with pytest.raises(
        ParamError, match=r"COM_OF_LOSS_T: no PARAM_VALUE from system 1 after 2 set"
    ):
        await params.set("COM_OF_LOSS_T", 2, param_type=INT32)
    assert px4.peer.param_value("COM_OF_LOSS_T") == 1.0


async def test_ardupilot_get_and_set_by_cast(ardupilot: Linked, settings: LinkSettings) -> None:
    ardupilot.peer.set_param("GUID_OPTIONS", 0, INT32)
    params = ParamClient(ardupilot.endpoint, settings.params, C_CAST)
    assert (await params.get("GUID_OPTIONS")).value == 0
    assert (await params.set("GUID_OPTIONS", 8)).value == 8
    assert ardupilot.peer.param_value("GUID_OPTIONS") == 8
    assert ardupilot.peer.of_type("PARAM_SET")[-1].param_value == 8.0


async def test_unknown_parameter_times_out_with_its_name(
    px4: Linked, settings: LinkSettings
) -> None:
    params = ParamClient(px4.endpoint, settings.params, BYTEWISE)
    with pytest.raises(ParamError, match=r"NO_SUCH_PARAM: no PARAM_VALUE .* 2 read attempt"):
        await params.get("NO_SUCH_PARAM")
    assert len(px4.peer.of_type("PARAM_REQUEST_READ")) == 2


async def test_a_set_the_autopilot_did_not_keep_is_an_error(
    ardupilot: Linked, settings: LinkSettings
) -> None:
    ardupilot.peer.set_param("GUID_TIMEOUT", 3.0, REAL32)
    original = ardupilot.peer._on_param_set
    ardupilot.peer._on_param_set = lambda msg: ardupilot.peer._send_param(msg.param_id)  # refuses
    params = ParamClient(ardupilot.endpoint, settings.params, C_CAST)
    with pytest.raises(ParamError, match=r"GUID_TIMEOUT: asked for 5.0, system 1 kept 3.0"):
        await params.set("GUID_TIMEOUT", 5.0)
    ardupilot.peer._on_param_set = original


async def test_a_stale_echo_before_the_real_one_does_not_fail_the_set(
    ardupilot: Linked, settings: LinkSettings
) -> None:
    peer = ardupilot.peer
    peer.set_param("GUID_OPTIONS", 0, INT32)
    apply = peer._on_param_set

    def late_read_reply_first(msg: object) -> None:
        peer._send_param("GUID_OPTIONS")  # e.g. a delayed answer to an earlier read
        apply(msg)

    peer._on_param_set = late_read_reply_first
    params = ParamClient(ardupilot.endpoint, settings.params, C_CAST)
    assert (await params.set("GUID_OPTIONS", 8, param_type=INT32)).value == 8
    assert len(peer.of_type("PARAM_SET")) == 1


async def test_a_gimbals_parameter_of_the_same_name_is_not_the_autopilots(
    ardupilot: Linked, settings: LinkSettings
) -> None:
    """PARAM_VALUE is broadcast: another component of the vehicle (a gimbal, 154) may send
    a parameter of the same name, which must not answer the read of the autopilot's."""
    peer = ardupilot.peer
    peer.set_param("GUID_TIMEOUT", 3.0, REAL32)
    original = peer._on_param_request_read

    def gimbal_first(msg: object) -> None:
        gimbal = mavlink.MAVLink_param_value_message(b"GUID_TIMEOUT", 99.0, REAL32, 1, 0)
        peer.write(peer.pack(gimbal, component=mavlink.MAV_COMP_ID_GIMBAL))
        original(msg)

    peer._on_param_request_read = gimbal_first
    params = ParamClient(ardupilot.endpoint, settings.params, C_CAST)
    assert (await params.get("GUID_TIMEOUT")).value == 3.0


async def test_names_longer_than_16_are_refused_before_sending(
    px4: Linked, settings: LinkSettings
) -> None:
    params = ParamClient(px4.endpoint, settings.params, BYTEWISE)
    with pytest.raises(ParamError, match=r"1\.\.16 ASCII"):
        await params.get("A_PARAMETER_NAME_TOO_LONG")
    assert px4.peer.of_type("PARAM_REQUEST_READ") == []
