"""UDP as pymavlink does it: ``udpin`` listens and answers the last sender of MAVLink,
``udpout`` sends."""

from __future__ import annotations

import asyncio
import ipaddress
import logging
import socket
from collections import deque
from typing import Any

from mavdq.errors import UserError
from mavdq.link.connection import UdpSpec
from mavdq.link.transports.base import ByteTransport

log = logging.getLogger(__name__)

Address = tuple[Any, ...]


DRAIN_MAX = 64
"""Datagrams one readiness event reads at most before the loop runs anything else."""
RECV_SIZE = 65535
"""the largest UDP payload (asyncio's datagram transport reads this much too)"""
MAVLINK_MAGIC = (0xFD, 0xFE)
"""the first byte of a MAVLink 2 and of a MAVLink 1 frame"""


class UdpTransport(ByteTransport):
    """One non-blocking UDP socket on the event loop's selector. ``peer`` is where
    :meth:`send` goes; ``None`` until a udpin hears someone.

    Each readiness event reads every datagram already queued on the socket, up to
    :data:`DRAIN_MAX`, where asyncio's datagram transport reads one and goes back to
    ``select``. PX4 and the mock send LOCAL_POSITION_NED just before the ATTITUDE that
    ticks the loop: the ATTITUDE is queued while the position is handled, and is now
    read at once instead of after another round of the loop
    (benchmarks/bench_wire_latency.py). Sends go straight to the socket; what the kernel
    cannot take at once waits in order for the socket to be writable, as asyncio's do.
    """

    def __init__(
        self,
        spec: UdpSpec,
        sock: socket.socket,
        peer: Address | None,
        loop: asyncio.AbstractEventLoop,
    ) -> None:
        super().__init__(spec)
        self.spec: UdpSpec = spec
        self.peer = peer
        self.unsent = 0  # udpin packets dropped because nobody has spoken to us yet
        self._sock: socket.socket | None = sock
        self._loop = loop
        self._backlog: deque[tuple[bytes, Address]] = deque()
        loop.add_reader(sock.fileno(), self._read_ready)

    @classmethod
    async def open(cls, spec: UdpSpec) -> UdpTransport:
        loop = asyncio.get_running_loop()
        try:
            family, address = await resolve_udp(spec.host, spec.port)
        except socket.gaierror as exc:
            raise UserError(
                f"{spec.url}: cannot resolve host {spec.host!r}: {exc.strerror}"
            ) from None
        if spec.mode == "udpin":
            peer: Address | None = None
            local: Address = address
        else:
            peer = address
            local = (local_host_for(str(address[0]), family), 0)
        sock = socket.socket(family, socket.SOCK_DGRAM)
        try:
            sock.setblocking(False)
            sock.bind(local[:2])
        except OSError as exc:
            sock.close()
            hint = (
                " — is another GCS (QGroundControl, MAVProxy) using it?"
                if spec.mode == "udpin"
                else ""
            )
            raise UserError(f"{spec.url}: cannot open UDP socket: {exc.strerror}{hint}") from None
        return cls(spec, sock, peer, loop)

    @property
    def local_address(self) -> Address:
        """The bound address (``udpin:HOST:0`` picks a free port; read it here)."""
        if self._sock is None:
            raise RuntimeError("transport is closed")
        return tuple(self._sock.getsockname())

    def close(self) -> None:
        sock = self._sock
        if sock is None:
            return
        self._sock = None
        self._loop.remove_reader(sock.fileno())
        if self._backlog:
            self._loop.remove_writer(sock.fileno())
            self._backlog.clear()
        sock.close()

    def _closed(self) -> bool:
        return self._sock is None

    def _write(self, data: bytes) -> None:
        peer = self.peer
        if peer is None:
            self.unsent += 1
            return
        if self._backlog:  # keep the order: behind what already waits
            self._backlog.append((data, peer))
            return
        sock = self._sock
        assert sock is not None  # (send checked it)
        try:
            sock.sendto(data, peer)
        except (BlockingIOError, InterruptedError):
            self._backlog.append((data, peer))
            self._loop.add_writer(sock.fileno(), self._write_ready)
        except OSError as exc:
            self._error(exc)

    def _write_ready(self) -> None:
        sock = self._sock
        backlog = self._backlog
        assert sock is not None  # (close removes the writer)
        while backlog:
            data, peer = backlog[0]
            try:
                sock.sendto(data, peer)
            except (BlockingIOError, InterruptedError):
                return
            except OSError as exc:
                self._error(exc)
            backlog.popleft()
        self._loop.remove_writer(sock.fileno())

    def _read_ready(self) -> None:
        for _ in range(DRAIN_MAX):
            sock = self._sock
            if sock is None:
                return  # the receiver closed the link
            try:
                data, addr = sock.recvfrom(RECV_SIZE)
            except (BlockingIOError, InterruptedError):
                return
            except OSError as exc:
                self._error(exc)
                return
            if self.spec.mode == "udpin" and data and data[0] in MAVLINK_MAGIC:
                # pymavlink udpin: reply to whoever spoke last, in MAVLink (one stray
                # datagram of anything else sent every setpoint after it astray)
                self.peer = addr
            self._receiver(data)

    def _error(self, exc: OSError) -> None:
        # ICMP "port unreachable" while the peer is not up yet: count it, keep going.
        self.send_errors += 1
        log.debug("%s: %s", self.spec.url, exc)


async def resolve_udp(host: str, port: int) -> tuple[int, Address]:
    """``host:port`` as a UDP socket's family and address, IPv4 first.

    A name such as ``localhost`` may resolve to ``::1`` before ``127.0.0.1`` (RFC 6724
    order, with Debian's and Fedora's /etc/hosts), while PX4 SITL, ArduPilot SITL and
    MAVProxy speak IPv4 UDP, as pymavlink does. An IPv6 literal resolves to IPv6 only,
    and a name with IPv6 addresses only stays IPv6. ``socket.gaierror`` when it does
    not resolve.
    """
    infos = await asyncio.get_running_loop().getaddrinfo(host, port, type=socket.SOCK_DGRAM)
    family, _, _, _, address = min(infos, key=lambda info: info[0] != socket.AF_INET)
    return family, address


def local_host_for(host: str, family: int | None = None) -> str:
    """Where a socket that talks to ``host`` binds: loopback for a loopback peer (nothing
    leaves the machine, nothing outside can reach the socket), otherwise every interface.

    ``host`` is an address literal or a name; only ``localhost`` counts as a loopback
    name (others are not resolved here). ``family`` is the socket's; without it, an
    IPv6 literal means IPv6 and anything else IPv4, as a socket that sends to an
    unresolved name resolves it.
    """
    try:
        address = ipaddress.ip_address(host)
    except ValueError:
        address = None
    loopback = host.lower() == "localhost" if address is None else address.is_loopback
    if family is None:
        ipv6 = address is not None and address.version == 6
        family = socket.AF_INET6 if ipv6 else socket.AF_INET
    if family == socket.AF_INET6:
        return "::1" if loopback else "::"
    return "127.0.0.1" if loopback else "0.0.0.0"
