"""The mock autopilot on a serial line, as a flight controller's telemetry port looks.

``mavdq sim --listen pty`` opens a pseudo-terminal pair and serves on its master side;
the slave's path (``/dev/pts/N``) is what ``mavdq fly --connect /dev/pts/N --baud B``
opens, as it would a USB radio. ``--listen serial:/dev/ttyUSB0:921600`` serves on a
real device instead (hardware in the loop through a USB-serial adapter).

A pty carries bytes as fast as they are written, whatever the baud rate: the baud
budget (``mavdq.preflight.budget``) is arithmetic, not something this link enforces.
Bytes the other side does not read in time are dropped here, as a radio's full buffer
would drop them, and counted.
"""

from __future__ import annotations

import asyncio
import errno
import os
import termios
from collections.abc import Callable

from mavdq.errors import UserError
from mavdq.link.transports.serial import (
    READ_CHUNK,
    PendingWriter,
    baud_constant,
    open_raw,
    raw_attributes,
)

MAX_PENDING_BYTES = 65536
"""Writes that wait for the reader beyond this are dropped (a radio's buffer is smaller)."""


def _ignore_write_error(exc: OSError) -> None:
    pass  # counted in dropped_bytes: a radio does not report what it lost


class SerialLink:
    """One raw tty file descriptor: ``on_bytes`` for what arrives, ``send`` to write."""

    def __init__(
        self, fd: int, name: str, on_bytes: Callable[[bytes], None], keep_open: int | None
    ) -> None:
        self.fd: int | None = fd
        self.name = name
        self._on_bytes = on_bytes
        self._keep_open = keep_open  # the pty slave, held so the master never sees a hang-up
        self._loop = asyncio.get_running_loop()
        self._writer = PendingWriter(fd, self._loop, _ignore_write_error, MAX_PENDING_BYTES)
        os.set_blocking(fd, False)
        self._loop.add_reader(fd, self._readable)

    @property
    def dropped_bytes(self) -> int:
        """Bytes lost to failed writes or to a full buffer."""
        return self._writer.dropped_bytes

    @classmethod
    def open_pty(cls, on_bytes: Callable[[bytes], None]) -> SerialLink:
        master, slave = os.openpty()
        # Raw before anyone opens the slave: no echo, no line editing of MAVLink bytes.
        attrs = termios.tcgetattr(slave)
        termios.tcsetattr(slave, termios.TCSANOW, raw_attributes(attrs, attrs[4]))
        return cls(master, os.ttyname(slave), on_bytes, keep_open=slave)

    @classmethod
    def open_device(cls, device: str, baud: int, on_bytes: Callable[[bytes], None]) -> SerialLink:
        speed = baud_constant(baud)
        try:
            fd = open_raw(device, speed)
        except OSError as exc:
            raise UserError(f"--listen serial:{device}: cannot open: {exc.strerror}") from None
        except termios.error as exc:
            raise UserError(
                f"--listen serial:{device}: not a serial port ({exc.args[-1]})"
            ) from None
        return cls(fd, device, on_bytes, keep_open=None)

    def send(self, data: bytes) -> None:
        if self.fd is not None:
            self._writer.write(data)

    def _readable(self) -> None:
        assert self.fd is not None
        try:
            data = os.read(self.fd, READ_CHUNK)
        except BlockingIOError:
            return
        except OSError as exc:
            if exc.errno == errno.EIO:  # no slave open right now: nothing to read
                return
            raise
        if data:
            self._on_bytes(data)

    def close(self) -> None:
        if self.fd is None:
            return
        self._loop.remove_reader(self.fd)
        self._writer.stop()
        os.close(self.fd)
        self.fd = None
        if self._keep_open is not None:
            os.close(self._keep_open)
            self._keep_open = None
