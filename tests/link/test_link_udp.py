"""The UDP transport on loopback: a burst is read in one go, sends keep their order.

Loopback ``sendto`` queues the datagram on the receiving socket before it returns, so
every datagram a test sends before it yields to the loop is waiting when the loop looks.
"""

from __future__ import annotations

import asyncio
import contextlib
import socket
from collections.abc import AsyncIterator
from typing import Any

import pytest

from mavdq.link.connection import parse_connection
from mavdq.link.transports.udp import DRAIN_MAX, UdpTransport


class Reads:
    """What the receiver got, and whether the loop ran anything between two datagrams."""

    def __init__(self) -> None:
        self.data: list[bytes] = []
        self.marks: list[int] = []  # datagrams received when a call_soon'd mark ran

    def __call__(self, data: bytes) -> None:
        if not self.data:
            asyncio.get_running_loop().call_soon(lambda: self.marks.append(len(self.data)))
        self.data.append(data)


@pytest.fixture
async def udpin() -> AsyncIterator[UdpTransport]:
    transport = await UdpTransport.open(parse_connection("udpin:127.0.0.1:0"))
    yield transport
    transport.close()


@pytest.fixture
def sender() -> Any:
    sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    sock.bind(("127.0.0.1", 0))
    yield sock
    sock.close()


async def until(condition: Any, timeout_s: float = 5.0) -> None:
    deadline = asyncio.get_running_loop().time() + timeout_s
    while not condition():
        assert asyncio.get_running_loop().time() < deadline, "timed out"
        await asyncio.sleep(0.001)


async def test_datagrams_queued_together_are_read_before_the_loop_runs_anything_else(
    udpin: UdpTransport, sender: socket.socket
) -> None:
    reads = Reads()
    udpin.set_receiver(reads)
    burst = [bytes([i]) * (i + 1) for i in range(5)]
    for data in burst:
        sender.sendto(data, udpin.local_address)
    await until(lambda: reads.marks)
    assert reads.data == burst  # in order, each datagram whole
    assert reads.marks == [5]  # the mark scheduled at the first ran after the fifth


async def test_one_readiness_event_reads_at_most_drain_max_datagrams(
    udpin: UdpTransport, sender: socket.socket
) -> None:
    reads = Reads()
    udpin.set_receiver(reads)
    for i in range(DRAIN_MAX + 3):
        sender.sendto(i.to_bytes(2, "big"), udpin.local_address)
    await until(lambda: len(reads.data) == DRAIN_MAX + 3)
    assert reads.marks == [DRAIN_MAX]  # the loop had its turn after DRAIN_MAX of them
    assert [int.from_bytes(d, "big") for d in reads.data] == list(range(DRAIN_MAX + 3))


async def test_udpin_answers_whoever_spoke_mavlink_last(
    udpin: UdpTransport, sender: socket.socket
) -> None:
    other = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    other.bind(("127.0.0.1", 0))
    other.setblocking(False)
    reads = Reads()
    udpin.set_receiver(reads)
    try:
        udpin.send(b"nobody yet")
        assert udpin.unsent == 1
        sender.sendto(b"\xfda", udpin.local_address)  # MAVLink 2's first byte
        other.sendto(b"\xfeb", udpin.local_address)  # MAVLink 1's
        await until(lambda: len(reads.data) == 2)
        udpin.send(b"to the last")
        assert other.recvfrom(100) == (b"to the last", udpin.local_address)
        # a stray datagram that is no MAVLink is read (the parser counts it), and the
        # setpoints stay with the last to speak MAVLink
        sender.sendto(b"junk", udpin.local_address)
        await until(lambda: len(reads.data) == 3)
        udpin.send(b"still there")
        assert other.recvfrom(100) == (b"still there", udpin.local_address)
    finally:
        other.close()


async def test_a_closed_transport_reads_nothing_and_counts_what_it_is_asked_to_send(
    udpin: UdpTransport, sender: socket.socket
) -> None:
    reads = Reads()
    udpin.set_receiver(reads)
    address = udpin.local_address
    udpin.close()
    udpin.close()  # idempotent
    sender.sendto(b"late", address)
    await asyncio.sleep(0.05)
    assert reads.data == []
    udpin.send(b"x")
    assert udpin.send_errors == 1
    with pytest.raises(RuntimeError, match="closed"):
        udpin.local_address  # noqa: B018


async def test_the_receiver_closing_the_link_mid_burst_stops_the_reads(
    udpin: UdpTransport, sender: socket.socket
) -> None:
    got: list[bytes] = []

    def receiver(data: bytes) -> None:
        got.append(data)
        if len(got) == 2:
            udpin.close()

    udpin.set_receiver(receiver)
    for i in range(4):
        sender.sendto(bytes([i]), udpin.local_address)
    await until(lambda: len(got) >= 2)
    await asyncio.sleep(0.05)
    assert got == [b"\x00", b"\x01"]


class _Stubborn(socket.socket):
    """A socket whose kernel buffer is "full" for its first ``refusals`` sends, as a
    busy link's is; loopback cannot be made to refuse a datagram on demand."""

    refusals = 0

    def sendto(self, data: Any, address: Any) -> int:  # type: ignore[override]
        if self.refusals > 0:
            self.refusals -= 1
            raise BlockingIOError
        return super().sendto(data, address)


async def test_what_the_kernel_cannot_take_waits_and_leaves_in_order() -> None:
    receiver = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    receiver.bind(("127.0.0.1", 0))
    receiver.setblocking(False)
    sock = _Stubborn(socket.AF_INET, socket.SOCK_DGRAM)
    sock.bind(("127.0.0.1", 0))
    sock.setblocking(False)
    sock.refusals = 2
    spec = parse_connection(f"udpout:127.0.0.1:{receiver.getsockname()[1]}")
    transport = UdpTransport(spec, sock, receiver.getsockname(), asyncio.get_running_loop())
    try:
        for i in range(4):
            transport.send(bytes([i]))
        got: list[bytes] = []

        def arrived() -> bool:
            with contextlib.suppress(BlockingIOError):
                got.append(receiver.recv(10))
            return len(got) == 4

        await until(arrived)
        assert got == [b"\x00", b"\x01", b"\x02", b"\x03"]
        assert transport.send_errors == 0
        assert sock.refusals == 0
    finally:
        transport.close()
        receiver.close()
