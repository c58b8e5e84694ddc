"""The byte pipes under the endpoint: UDP, TCP and serial, and the opener for connection
strings. Each transport only moves bytes (:class:`~mavdq.link.transport.Transport`)."""

from __future__ import annotations

from mavdq.link.connection import ConnectionSpec, SerialSpec, TcpSpec, UdpSpec
from mavdq.link.transport import Transport


async def open_transport(spec: ConnectionSpec, connect_timeout_s: float) -> Transport:
    """Open the transport a connection string names; failures are one-line ``UserError``s."""
    # Imported here so that a serial-less platform (no termios) can still use UDP and TCP.
    if isinstance(spec, UdpSpec):
        from mavdq.link.transports.udp import UdpTransport

        return await UdpTransport.open(spec)
    if isinstance(spec, TcpSpec):
        from mavdq.link.transports.tcp import TcpTransport

        return await TcpTransport.open(spec, connect_timeout_s)
    if isinstance(spec, SerialSpec):
        from mavdq.link.transports.serial import SerialTransport

        return SerialTransport.open(spec)
    raise TypeError(f"not a connection spec: {spec!r}")


__all__ = ["open_transport"]
