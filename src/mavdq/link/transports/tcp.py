"""TCP client (``tcp:HOST:PORT``), as ArduPilot SITL serves MAVLink on 5760."""

from __future__ import annotations

import asyncio
import logging

from mavdq.errors import UserError
from mavdq.link.connection import TcpSpec
from mavdq.link.transports.base import AsyncioTransport

log = logging.getLogger(__name__)


class _Protocol(asyncio.Protocol):
    def __init__(self, owner: TcpTransport) -> None:
        self._owner = owner

    def data_received(self, data: bytes) -> None:
        self._owner._receiver(data)

    def connection_lost(self, exc: Exception | None) -> None:
        self._owner._on_lost(exc)


class TcpTransport(AsyncioTransport):
    """A stream socket; ``data_received`` hands each read straight to the receiver."""

    _transport: asyncio.Transport | None

    def __init__(self, spec: TcpSpec) -> None:
        super().__init__(spec)
        self.spec: TcpSpec = spec
        self.lost = False

    @classmethod
    async def open(cls, spec: TcpSpec, connect_timeout_s: float) -> TcpTransport:
        self = cls(spec)
        loop = asyncio.get_running_loop()
        try:
            transport, _ = await asyncio.wait_for(
                loop.create_connection(lambda: _Protocol(self), spec.host, spec.port),
                timeout=connect_timeout_s,
            )
        except ConnectionRefusedError:
            raise UserError(
                f"{spec.url}: connection refused — is the autopilot/SITL running?"
            ) from None
        except TimeoutError:
            raise UserError(
                f"{spec.url}: no answer within {connect_timeout_s:g} s — is the address right?"
            ) from None
        except OSError as exc:
            raise UserError(f"{spec.url}: cannot connect: {exc.strerror or exc}") from None
        self._transport = transport
        return self

    def _write(self, data: bytes) -> None:
        assert self._transport is not None  # (send checked it)
        self._transport.write(data)

    def _on_lost(self, exc: Exception | None) -> None:
        if self._transport is not None:  # not our own close()
            self.lost = True
            log.warning("%s: connection lost%s", self.spec.url, f": {exc}" if exc else "")
