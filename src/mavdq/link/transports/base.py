"""What the UDP, TCP and serial transports share, so each one only says how bytes leave.

``ByteTransport`` holds the receiver and the error count and refuses a send once the
transport is closed (counted in ``send_errors``, never raised: the endpoint's sender
must not die with its link). ``AsyncioTransport`` adds TCP's: an asyncio transport that
does the buffering, and its close (UDP keeps its own socket on the loop's selector, to
read a burst of datagrams in one go: :mod:`mavdq.link.transports.udp`).
"""

from __future__ import annotations

import asyncio
from typing import TYPE_CHECKING

from mavdq.link.transport import Receiver

if TYPE_CHECKING:
    from mavdq.link.connection import ConnectionSpec


def _ignore(data: bytes) -> None:
    pass


class ByteTransport:
    """Receiver slot, ``send_errors`` and the closed check of ``send``; subclasses write."""

    def __init__(self, spec: ConnectionSpec) -> None:
        self.spec = spec
        self.send_errors = 0
        self._receiver: Receiver = _ignore

    def set_receiver(self, callback: Receiver) -> None:
        self._receiver = callback

    def send(self, data: bytes) -> None:
        if self._closed():
            self.send_errors += 1
            return
        self._write(data)

    def close(self) -> None:
        raise NotImplementedError

    def _closed(self) -> bool:
        raise NotImplementedError

    def _write(self, data: bytes) -> None:
        """Hand ``data`` to the open socket or device."""
        raise NotImplementedError


class AsyncioTransport(ByteTransport):
    """A transport over an asyncio one (which buffers); closed once closing or closed."""

    def __init__(self, spec: ConnectionSpec) -> None:
        super().__init__(spec)
        self._transport: asyncio.BaseTransport | None = None

    def close(self) -> None:
        if self._transport is not None:
            self._transport.close()
            self._transport = None

    def _closed(self) -> bool:
        transport = self._transport
        return transport is None or transport.is_closing()
