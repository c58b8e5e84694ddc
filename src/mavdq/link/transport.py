"""What the endpoint needs from a byte pipe: the ``Transport`` protocol, nothing else.

Any object with these three methods carries MAVLink for :class:`MavlinkEndpoint`:
the sockets and serial ports of :mod:`mavdq.link.transports`, or an in-process pipe to
a lockstep mock. The receiver is called synchronously by whoever owns the bytes (the
event loop for the real transports), once per datagram or read, never from another
thread. This module imports no transport, so a transport may import it.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Protocol

Receiver = Callable[[bytes], None]


class Transport(Protocol):
    def send(self, data: bytes) -> None:
        """Queue ``data`` (one or more whole packets) for the peer; never blocks."""

    def set_receiver(self, callback: Receiver) -> None:
        """Hand every received chunk of bytes to ``callback``."""

    def close(self) -> None:
        """Stop reading and release the socket or device; idempotent."""
