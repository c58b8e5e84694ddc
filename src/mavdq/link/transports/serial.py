"""Serial telemetry radios and USB ports: a raw termios fd read by ``loop.add_reader``.

The pieces here are shared with the mock's own serial line (:mod:`mavdq.sim.serial_link`):
the termios setup (:func:`open_raw`, :func:`raw_attributes`) and the non-blocking
writer (:class:`PendingWriter`), so both ends of a pty treat bytes alike.
"""

from __future__ import annotations

import asyncio
import errno
import logging
import os
import termios
from collections.abc import Callable
from typing import Any

from mavdq.errors import UserError
from mavdq.link.connection import SerialSpec
from mavdq.link.transports.base import ByteTransport

log = logging.getLogger(__name__)

READ_CHUNK = 4096
"""bytes asked of one ``os.read`` when the fd is readable"""
SEND_BACKLOG_BYTES = 1024
"""what of mavdq's may wait for the device beyond the kernel's own tty buffer (4 KiB on
Linux), about 20 setpoints; a frame past it is dropped and counted in ``send_errors``.
A device that stops reading (a flight controller's USB port that stalls, a radio that
holds CTS) would otherwise be sent every setpoint since, seconds late, once it reads
again, where a gap is what the autopilot's offboard timeout is there to see."""


def baud_constant(baud: int) -> int:
    """termios ``B<baud>`` for a standard rate, or a one-line ``UserError``."""
    constant = getattr(termios, f"B{baud}", None)
    if constant is None:
        raise UserError(
            f"baud rate {baud} is not one this system supports (e.g. 57600, 115200, 921600)"
        )
    return int(constant)


def raw_attributes(attrs: list[Any], speed: int) -> list[Any]:
    """``cfmakeraw`` plus 8N1, no flow control, receiver on, at ``speed``: bytes pass untouched."""
    iflag, oflag, cflag, lflag, _, _, cc = attrs
    iflag &= ~(
        termios.IGNBRK
        | termios.BRKINT
        | termios.PARMRK
        | termios.ISTRIP
        | termios.INLCR
        | termios.IGNCR
        | termios.ICRNL
        | termios.IXON
        | termios.IXOFF
    )
    oflag &= ~termios.OPOST
    lflag &= ~(termios.ECHO | termios.ECHONL | termios.ICANON | termios.ISIG | termios.IEXTEN)
    cflag &= ~(termios.CSIZE | termios.PARENB | termios.CSTOPB | termios.CRTSCTS)
    cflag |= termios.CS8 | termios.CREAD | termios.CLOCAL
    cc = list(cc)
    cc[termios.VMIN] = 1
    cc[termios.VTIME] = 0
    return [iflag, oflag, cflag, lflag, speed, speed, cc]


def open_raw(device: str, speed: int) -> int:
    """A non-blocking fd on ``device`` in raw mode at ``speed`` (a termios ``B`` constant).

    Raises what went wrong for the caller to word: ``OSError`` from opening,
    ``termios.error`` when the device is not a tty (the fd is closed then).
    """
    fd = os.open(device, os.O_RDWR | os.O_NOCTTY | os.O_NONBLOCK)
    try:
        termios.tcsetattr(fd, termios.TCSANOW, raw_attributes(termios.tcgetattr(fd), speed))
    except termios.error:
        os.close(fd)
        raise
    return fd


class PendingWriter:
    """Non-blocking writes to a raw fd, in order: what the device does not take at once
    waits in a buffer until ``add_writer`` says the fd is writable again.

    A failed write loses its bytes (counted in ``dropped_bytes``, reported to
    ``on_error``); so does a write that would grow the buffer past ``max_pending``, whole,
    as a radio's full buffer drops it (``None``: no limit; reported to ``on_full``).
    """

    def __init__(
        self,
        fd: int,
        loop: asyncio.AbstractEventLoop,
        on_error: Callable[[OSError], None],
        max_pending: int | None = None,
        on_full: Callable[[int], None] | None = None,
    ) -> None:
        self.dropped_bytes = 0
        self._fd = fd
        self._loop = loop
        self._on_error = on_error
        self._max_pending = max_pending
        self._on_full = on_full
        self._pending = bytearray()

    def write(self, data: bytes) -> None:
        if self._pending:
            self._queue(data)
            return
        try:
            written = os.write(self._fd, data)
        except BlockingIOError:
            written = 0
        except OSError as exc:
            self.dropped_bytes += len(data)
            self._on_error(exc)
            return
        if written < len(data):
            self._queue(data[written:])
            self._loop.add_writer(self._fd, self._writable)

    def stop(self) -> None:
        """No more writes (before the fd is closed); what waits is dropped."""
        self._loop.remove_writer(self._fd)
        self._pending.clear()

    def _queue(self, data: bytes) -> None:
        limit = self._max_pending
        if limit is not None and len(self._pending) + len(data) > limit:
            self.dropped_bytes += len(data)
            if self._on_full is not None:
                self._on_full(len(data))
        else:
            self._pending += data

    def _writable(self) -> None:
        try:
            written = os.write(self._fd, self._pending)
        except BlockingIOError:
            return
        except OSError as exc:
            written = len(self._pending)
            self.dropped_bytes += written
            self._on_error(exc)
        del self._pending[:written]
        if not self._pending:
            self._loop.remove_writer(self._fd)


class SerialTransport(ByteTransport):
    """A serial device in raw mode; writes that do not fit wait for ``add_writer``."""

    def __init__(self, spec: SerialSpec, fd: int, loop: asyncio.AbstractEventLoop) -> None:
        super().__init__(spec)
        self.spec: SerialSpec = spec
        self.lost = False
        self._fd: int | None = fd
        self._loop = loop
        self._writer = PendingWriter(
            fd, loop, self._on_write_error, SEND_BACKLOG_BYTES, on_full=self._on_backlog_full
        )

    @classmethod
    def open(cls, spec: SerialSpec) -> SerialTransport:
        speed = baud_constant(spec.baud)
        try:
            fd = open_raw(spec.device, speed)
        except FileNotFoundError:
            raise UserError(
                f"{spec.url}: no such device — is the radio/USB cable plugged in?"
            ) from None
        except PermissionError:
            raise UserError(
                f"{spec.url}: permission denied — add your user to the 'dialout' group"
            ) from None
        except OSError as exc:
            raise UserError(f"{spec.url}: cannot open: {exc.strerror}") from None
        except termios.error as exc:
            raise UserError(f"{spec.url}: not a serial port ({exc.args[-1]})") from None
        loop = asyncio.get_running_loop()
        self = cls(spec, fd, loop)
        loop.add_reader(fd, self._on_readable)
        return self

    def close(self) -> None:
        if self._fd is None:
            return
        self._loop.remove_reader(self._fd)
        self._writer.stop()
        os.close(self._fd)
        self._fd = None

    def _closed(self) -> bool:
        # A device that went away stays away (a new USB device is a new fd): what is sent
        # after it counts in send_errors, without a write and a warning per setpoint.
        return self._fd is None or self.lost

    def _write(self, data: bytes) -> None:
        self._writer.write(data)

    def _on_write_error(self, exc: OSError) -> None:
        self.send_errors += 1
        log.warning("%s: write failed: %s", self.spec.url, exc.strerror)

    def _on_backlog_full(self, size: int) -> None:
        self.send_errors += 1
        log.debug("%s: the device is not reading: %d bytes dropped", self.spec.url, size)

    def _on_readable(self) -> None:
        assert self._fd is not None
        try:
            data = os.read(self._fd, READ_CHUNK)
        except BlockingIOError:
            return
        except OSError as exc:
            if exc.errno != errno.EIO:  # EIO: the other end of a pty went away
                log.warning("%s: read failed: %s", self.spec.url, exc.strerror)
            data = b""
        if not data:
            self._on_lost()
            return
        self._receiver(data)

    def _on_lost(self) -> None:
        assert self._fd is not None
        self.lost = True
        self._loop.remove_reader(self._fd)
        self._writer.stop()
        log.warning("%s: device closed", self.spec.url)
