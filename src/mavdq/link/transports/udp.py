"""UDP as pymavlink does it: ``udpin`` listens and answers the last sender, ``udpout`` sends."""

from __future__ import annotations

import asyncio
import ipaddress
import logging
import socket
from typing import Any

from mavdq.errors import UserError
from mavdq.link.connection import UdpSpec
from mavdq.link.transports.base import AsyncioTransport

log = logging.getLogger(__name__)

Address = tuple[Any, ...]


class _Protocol(asyncio.DatagramProtocol):
    def __init__(self, owner: UdpTransport) -> None:
        self._owner = owner

    def datagram_received(self, data: bytes, addr: Address) -> None:
        self._owner._on_datagram(data, addr)

    def error_received(self, exc: Exception) -> None:
        # ICMP "port unreachable" while the peer is not up yet: count it, keep going.
        self._owner.send_errors += 1
        log.debug("%s: %s", self._owner.spec.url, exc)


class UdpTransport(AsyncioTransport):
    """One UDP socket. ``peer`` is where :meth:`send` goes; ``None`` until a udpin hears someone."""

    _transport: asyncio.DatagramTransport | None

    def __init__(self, spec: UdpSpec, peer: Address | None) -> None:
        super().__init__(spec)
        self.spec: UdpSpec = spec
        self.peer = peer
        self.unsent = 0  # udpin packets dropped because nobody has spoken to us yet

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
            self = cls(spec, peer=None)
            local: Address = address
        else:
            self = cls(spec, peer=address)
            local = (local_host_for(str(address[0]), family), 0)
        try:
            transport, _ = await loop.create_datagram_endpoint(
                lambda: _Protocol(self), local_addr=local[:2], family=family
            )
        except OSError as exc:
            hint = (
                " — is another GCS (QGroundControl, MAVProxy) using it?"
                if spec.mode == "udpin"
                else ""
            )
            raise UserError(f"{spec.url}: cannot open UDP socket: {exc.strerror}{hint}") from None
        self._transport = transport
        return self

    @property
    def local_address(self) -> Address:
        """The bound address (``udpin:HOST:0`` picks a free port; read it here)."""
        if self._transport is None:
            raise RuntimeError("transport is closed")
        return tuple(self._transport.get_extra_info("sockname"))

    def _write(self, data: bytes) -> None:
        if self.peer is None:
            self.unsent += 1
            return
        assert self._transport is not None  # (send checked it)
        self._transport.sendto(data, self.peer)

    def _on_datagram(self, data: bytes, addr: Address) -> None:
        if self.spec.mode == "udpin":
            self.peer = addr  # pymavlink udpin: reply to whoever spoke last
        self._receiver(data)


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
