"""The serial transport over a pseudo-terminal pair, as a telemetry radio would appear."""

from __future__ import annotations

import asyncio
import contextlib
import os
import termios

import pytest
from link_peer import Peer, attach_fd
from pymavlink.dialects.v20 import all as mavlink

from mavdq.errors import UserError
from mavdq.link import LinkSettings, MavlinkEndpoint, parse_connection
from mavdq.link.transports.serial import SerialTransport


@pytest.fixture
def pty_pair():
    master, slave = os.openpty()
    path = os.ttyname(slave)
    yield master, path
    for fd in (master, slave):
        with contextlib.suppress(OSError):  # a test may have closed it already
            os.close(fd)


async def test_heartbeats_over_a_pty_at_921600(
    pty_pair: tuple[int, str], settings: LinkSettings
) -> None:
    master, path = pty_pair
    transport = SerialTransport.open(parse_connection(path, baud=921600))
    endpoint = MavlinkEndpoint(transport, settings, name=path)
    endpoint.start()
    peer = Peer()
    detach = attach_fd(peer, master)
    try:
        attrs = termios.tcgetattr(transport._fd)
        assert attrs[4] == attrs[5] == termios.B921600
        assert not attrs[3] & (termios.ICANON | termios.ECHO)  # raw: no line editing, no echo
        peer.heartbeat()
        assert (await endpoint.wait_target()).system == 1
        beat = await peer.wait_for("HEARTBEAT", timeout=1.0)
        assert beat.type == mavlink.MAV_TYPE_GCS
        # A burst bigger than one read still arrives whole.
        burst = b"".join(
            peer.pack(mavlink.MAVLink_attitude_message(i, 0, 0, 0, 0, 0, 0)) for i in range(400)
        )
        got: list[int] = []
        endpoint.subscribe("ATTITUDE", lambda m, t: got.append(m.time_boot_ms))
        peer.write(burst)
        for _ in range(100):
            if len(got) == 400:
                break
            await asyncio.sleep(0.01)
        assert got == list(range(400))
        assert endpoint.stats.parse_errors == 0
    finally:
        detach()
        await endpoint.close()


async def _far_end_closed(transport: SerialTransport, master: int) -> None:
    """The other end of the line goes away (a USB radio unplugged)."""
    os.close(master)
    for _ in range(100):
        if transport.lost:
            break
        await asyncio.sleep(0.01)
    assert transport.lost


async def test_the_far_end_closing_marks_the_link_lost(pty_pair: tuple[int, str]) -> None:
    master, path = pty_pair
    transport = SerialTransport.open(parse_connection(path, baud=57600))
    try:
        await _far_end_closed(transport, master)
    finally:
        transport.close()
        transport.close()  # idempotent


async def test_what_is_sent_after_the_device_went_away_is_counted_not_written(
    pty_pair: tuple[int, str], caplog: pytest.LogCaptureFixture
) -> None:
    """A USB radio unplugged in flight: setpoints at 100 Hz must not each log a failed
    write until the flight ends."""
    master, path = pty_pair
    transport = SerialTransport.open(parse_connection(path, baud=57600))
    try:
        await _far_end_closed(transport, master)
        caplog.clear()
        for _ in range(5):
            transport.send(b"\xfd" + bytes(20))
        assert transport.send_errors == 5
        assert not [r for r in caplog.records if "write failed" in r.getMessage()]
    finally:
        transport.close()


async def test_missing_device_and_bad_baud_are_user_errors(tmp_path) -> None:
    with pytest.raises(UserError, match="no such device"):
        SerialTransport.open(parse_connection(str(tmp_path / "ttyNOPE"), baud=57600))
    with pytest.raises(UserError, match="baud rate 12345 is not one this system supports"):
        SerialTransport.open(parse_connection("/dev/ttyUSB0", baud=12345))
    plain = tmp_path / "plain_file"
    plain.write_bytes(b"")
    with pytest.raises(UserError, match="not a serial port"):
        SerialTransport.open(parse_connection(str(plain), baud=57600))


async def test_a_device_that_stops_reading_gets_no_backlog_of_stale_setpoints(
    pty_pair: tuple[int, str],
) -> None:
    """Past the kernel's buffer at most SEND_BACKLOG_BYTES wait; later frames are dropped
    whole and counted, and what the device reads once it reads again is whole frames."""
    from mavdq.link import MavlinkCodec
    from mavdq.link.transports.serial import SEND_BACKLOG_BYTES

    master, path = pty_pair
    transport = SerialTransport.open(parse_connection(path, baud=57600))
    codec = MavlinkCodec()
    sent = 0
    try:
        while transport.send_errors < 50 and sent < 20_000:
            frame = codec.encode(mavlink.MAVLink_attitude_message(sent, 0, 0, 0, 0, 0, 0))
            transport.send(frame)
            sent += 1
            assert len(transport._writer._pending) <= SEND_BACKLOG_BYTES
        assert transport.send_errors == 50, sent  # the bound was reached, and counted
        os.set_blocking(master, False)
        received = bytearray()
        for _ in range(200):  # the device reads again: the backlog drains
            with contextlib.suppress(BlockingIOError):
                while chunk := os.read(master, 65536):
                    received += chunk
            if not transport._writer._pending:
                break
            await asyncio.sleep(0.01)
        with contextlib.suppress(BlockingIOError):
            received += os.read(master, 65536)
        reader = MavlinkCodec(1, 1)
        decoded = reader.decode(bytes(received))
        assert reader.mav.total_receive_errors == 0
        assert {m.get_type() for m in decoded} == {"ATTITUDE"}
        got = [m.time_boot_ms for m in decoded]
        assert len(got) == sent - transport.send_errors  # every frame not dropped, whole
        assert got == sorted(got) and got[0] == 0
    finally:
        transport.close()
