"""The .tlog written through the endpoint reads back with pymavlink's own tlog reader, and
mavdq's reader (``read_tlog``) gives what pymavlink's gives, whatever the file holds."""

from __future__ import annotations

import asyncio
import struct
import time
from pathlib import Path

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from link_peer import Peer, linked_udp
from pymavlink import mavutil
from pymavlink.dialects.v20 import all as mavlink

from mavdq.link import LinkSettings, TlogWriter
from mavdq.link.tlog import read_tlog


async def test_every_packet_in_and_out_is_recorded_and_readable(
    tmp_path: Path, settings: LinkSettings
) -> None:
    path = tmp_path / "flight" / "flight.tlog"
    start = time.time()
    async with TlogWriter(path, settings.tlog_flush_period_s) as tlog:
        linked = await linked_udp(settings, Peer(), tlog=tlog)
        try:
            for t_ms in range(5):
                linked.peer.send(mavlink.MAVLink_attitude_message(t_ms, 0.1 * t_ms, 0, 0, 0, 0, 0))
            await linked.peer.wait_for("HEARTBEAT")
            await asyncio.sleep(0.1)
        finally:
            await linked.endpoint.close()
            linked.peer_socket.transport.close()
        stats = linked.endpoint.stats
    assert tlog.records == stats.packets_in + stats.packets_out

    reader = mavutil.mavlink_connection(str(path))
    records = []
    while (msg := reader.recv_match()) is not None:
        records.append(msg)
    assert len(records) == tlog.records
    assert [m.get_type() for m in records].count("BAD_DATA") == 0
    attitudes = [m for m in records if m.get_type() == "ATTITUDE"]
    assert [m.time_boot_ms for m in attitudes] == [0, 1, 2, 3, 4]
    ours = [m for m in records if m.get_srcSystem() == 255]
    assert ours and all(m.get_type() == "HEARTBEAT" for m in ours)
    stamps = [m._timestamp for m in records]
    assert stamps == sorted(stamps)
    assert start - 1.0 <= stamps[0] <= stamps[-1] <= time.time() + 1.0


async def test_records_are_timestamp_then_packet(tmp_path: Path) -> None:
    path = tmp_path / "raw.tlog"
    async with TlogWriter(path, flush_period_s=10.0) as tlog:  # only the final flush writes
        tlog(1_700_000_000_123_456, b"\xfd\x01\x02")
        tlog(1_700_000_000_223_456, b"\xfe\x03")
    data = path.read_bytes()
    assert (
        data
        == struct.pack(">Q", 1_700_000_000_123_456)
        + b"\xfd\x01\x02"
        + struct.pack(">Q", 1_700_000_000_223_456)
        + b"\xfe\x03"
    )
    tlog(1, b"after close")  # ignored, never raises
    assert path.read_bytes() == data


async def test_periodic_flush_writes_before_close(tmp_path: Path) -> None:
    path = tmp_path / "periodic.tlog"
    tlog = await TlogWriter(path, flush_period_s=0.02).start()
    try:
        tlog(5, b"abc")
        for _ in range(50):
            await asyncio.sleep(0.02)
            if path.stat().st_size:
                break
        assert path.read_bytes() == struct.pack(">Q", 5) + b"abc"
    finally:
        await tlog.close()


def _written_tlog(path: Path) -> list[tuple[int, mavlink.MAVLink_message]]:
    """A tlog of MAVLink 2 and 1 frames, one with a bad CRC, as (µs, message) written."""
    v2 = mavlink.MAVLink(None, srcSystem=1, srcComponent=1)
    messages = [
        mavlink.MAVLink_heartbeat_message(2, 12, 0, 0, 3, 3),
        mavlink.MAVLink_attitude_message(10, 0.1, -0.2, 0.3, 0.01, 0.02, 0.03),
        mavlink.MAVLink_local_position_ned_message(10, 1.0, 2.0, -3.0, 0.1, 0.2, 0.3),
        mavlink.MAVLink_set_attitude_target_message(
            10, 1, 1, 128, [1, 0, 0, 0], 0.1, 0.2, 0.3, 0.6
        ),
        mavlink.MAVLink_attitude_message(20, 0.0, 0.0, 1.5, 0.0, 0.0, 0.0),
    ]
    records, kept = b"", []
    for k, msg in enumerate(messages):
        packet = bytes(msg.pack(v2, force_mavlink1=k == 4))  # the last as MAVLink 1
        stamp = 1_700_000_000_000_000 + 10_000 * k
        records += struct.pack(">Q", stamp) + packet
        kept.append((stamp, msg))
    bad = bytearray(mavlink.MAVLink_attitude_message(30, 9.0, 9.0, 9.0, 0, 0, 0).pack(v2))
    bad[-1] ^= 0xFF
    path.write_bytes(records + struct.pack(">Q", 1) + bytes(bad))
    return kept


def test_the_tlog_reader_gives_what_pymavlinks_reader_gives_for_the_ids_asked(
    tmp_path: Path,
) -> None:
    path = tmp_path / "flight.tlog"
    written = _written_tlog(path)
    wanted = {mavlink.MAVLINK_MSG_ID_ATTITUDE, mavlink.MAVLINK_MSG_ID_SET_ATTITUDE_TARGET}
    got = list(read_tlog(path, wanted))
    theirs = []
    reader = mavutil.mavlink_connection(str(path))
    while (msg := reader.recv_match(type=["ATTITUDE", "SET_ATTITUDE_TARGET"])) is not None:
        theirs.append((msg._timestamp, msg.to_dict()))
    assert [(t, m.to_dict()) for t, m in got] == theirs  # the bad-CRC frame left out by both
    assert [m.get_type() for _, m in got] == ["ATTITUDE", "SET_ATTITUDE_TARGET", "ATTITUDE"]
    assert [t for t, _ in got] == [written[k][0] * 1.0e-6 for k in (1, 3, 4)]


def test_the_tlog_reader_stops_at_a_cut_record_and_keeps_what_came_before(
    tmp_path: Path,
) -> None:
    path = tmp_path / "flight.tlog"
    _written_tlog(path)
    data = path.read_bytes()
    every = {mavlink.MAVLINK_MSG_ID_HEARTBEAT, mavlink.MAVLINK_MSG_ID_ATTITUDE}
    whole = [m.get_type() for _, m in read_tlog(path, every)]
    for cut in range(len(data)):
        path.write_bytes(data[:cut])
        kept = [m.get_type() for _, m in read_tlog(path, every)]
        assert kept == whole[: len(kept)]
    path.write_bytes(b"\x00garbage" * 7)
    assert list(read_tlog(path, every)) == []


@settings(settings.get_profile("mavdq-safety"))
@given(
    cuts=st.lists(st.integers(0, 400), max_size=4),
    flips=st.lists(st.tuples(st.integers(0, 400), st.integers(0, 255)), max_size=6),
    garbage=st.binary(max_size=64),
)
def test_whatever_a_tlog_holds_it_is_read_without_an_exception(
    tmp_path_factory: pytest.TempPathFactory,
    cuts: list[int],
    flips: list[tuple[int, int]],
    garbage: bytes,
) -> None:
    """A damaged file (bytes changed, cut, garbage appended) ends the reading or skips a
    frame, never raises: identify then says in one line what it could not find."""
    path = tmp_path_factory.mktemp("fuzz") / "flight.tlog"
    _written_tlog(path)
    data = bytearray(path.read_bytes())
    for at, value in flips:
        data[at % len(data)] = value
    for at in cuts:
        del data[at % max(len(data), 1) :]
    path.write_bytes(bytes(data) + garbage)
    for stamp, msg in read_tlog(path, range(256)):
        assert isinstance(stamp, float) and msg.get_type() != "BAD_DATA"
