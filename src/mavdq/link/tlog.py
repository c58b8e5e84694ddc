"""Raw MAVLink ``.tlog`` recording, in the format MAVProxy, MAVExplorer and QGroundControl read.

Each record is an 8-byte big-endian UNIX timestamp in microseconds followed by one
raw packet exactly as it crossed the wire. The endpoint calls the writer
synchronously with each packet; the writer only appends to a buffer, and a task
writes the buffer out through aiofiles every ``flush_period_s``, so disk latency
never reaches the receive or send path. A write that fails (a full disk, a pulled card)
ends the recording, told once through ``on_write_error``; the link goes on.
"""

from __future__ import annotations

import asyncio
import contextlib
import struct
from collections.abc import Callable, Collection, Iterator
from pathlib import Path
from types import TracebackType
from typing import TYPE_CHECKING

import aiofiles
from pymavlink.dialects.v20 import all as mavlink

from mavdq.errors import UserError
from mavdq.link.codec import decode_frame

if TYPE_CHECKING:
    from aiofiles.threadpool.binary import AsyncBufferedIOBase

    from mavdq.link.endpoint import Message

TlogSink = Callable[[int, bytes], None]
"""``sink(unix_time_us, raw_packet)``: where the endpoint records every packet."""

_TIMESTAMP = struct.Struct(">Q")
_V2_MAGIC, _V1_MAGIC = 0xFD, 0xFE
_SIGNED = mavlink.MAVLINK_IFLAG_SIGNED


def tlog_record(unix_time_us: int, packet: bytes) -> bytes:
    return _TIMESTAMP.pack(unix_time_us) + packet


def read_tlog(path: str | Path, msg_ids: Collection[int]) -> Iterator[tuple[float, Message]]:
    """``(UNIX time in s, message)`` of each record whose message id is in ``msg_ids``, in
    the file's order; the other records are skipped undecoded.

    Reading stops at the first record that is not a whole MAVLink frame (the tail of a
    flight cut short, or something that is no tlog): what came before it is kept. A frame
    with a bad CRC is skipped. OSError when the file cannot be read. pymavlink's
    ``mavutil`` reader decodes every record in Python, about 25 µs each; this decodes
    only the wanted ones, on the link's own decoder.
    """
    data = Path(path).read_bytes()
    mav = mavlink.MAVLink(None)
    size = len(data)
    at = 0
    while at + _TIMESTAMP.size + 2 <= size:
        frame = at + _TIMESTAMP.size
        magic, length = data[frame], data[frame + 1]
        if magic == _V2_MAGIC:
            if frame + 10 > size:
                return
            end = frame + 12 + length + (13 if data[frame + 2] & _SIGNED else 0)
            msg_id = data[frame + 7] | data[frame + 8] << 8 | data[frame + 9] << 16
        elif magic == _V1_MAGIC:
            end = frame + 8 + length
            msg_id = data[frame + 5] if frame + 6 <= size else -1
        else:
            return
        if end > size:
            return
        if msg_id in msg_ids:
            msg = decode_frame(mav, data[frame:end])
            if msg is not None:
                (unix_time_us,) = _TIMESTAMP.unpack_from(data, at)
                yield unix_time_us * 1.0e-6, msg  # mavutil's expression, to the bit
        at = end


class TlogWriter:
    """A :data:`TlogSink` that writes a ``.tlog`` file off the hot path.

    ``async with TlogWriter(path, flush_period_s) as tlog: endpoint = ...(tlog=tlog)``
    """

    def __init__(self, path: str | Path, flush_period_s: float) -> None:
        self.path = Path(path)
        self.flush_period_s = flush_period_s
        self.records = 0
        self.write_error: str | None = None
        """why the tlog stopped being written (None: it did not)"""
        self.on_write_error: Callable[[str], None] | None = None
        self._buffer = bytearray()
        self._file: AsyncBufferedIOBase | None = None
        self._task: asyncio.Task[None] | None = None
        self._stop = asyncio.Event()
        self._closed = False

    def __call__(self, unix_time_us: int, packet: bytes) -> None:
        if self._closed:
            return
        self._buffer += tlog_record(unix_time_us, packet)
        self.records += 1

    async def start(self) -> TlogWriter:
        try:
            self.path.parent.mkdir(parents=True, exist_ok=True)
            self._file = await aiofiles.open(self.path, "wb")
        except OSError as exc:
            raise UserError(f"cannot write the tlog {self.path}: {exc.strerror}") from None
        self._task = asyncio.create_task(self._flush_loop(), name=f"tlog {self.path.name}")
        return self

    async def flush(self) -> None:
        """Write out what is buffered now (the flush task does this periodically)."""
        if not self._buffer or self._file is None:
            return
        chunk, self._buffer = bytes(self._buffer), bytearray()
        try:
            await self._file.write(chunk)
            await self._file.flush()
        except OSError as exc:
            self._failed(exc)

    def _failed(self, exc: OSError) -> None:
        """A write failed: recording ends here (packets stop being kept), once, told."""
        if self.write_error is not None:
            return
        self.write_error = f"{self.path}: {exc.strerror or exc}"
        self._closed = True
        self._buffer.clear()
        if self.on_write_error is not None:
            self.on_write_error(self.write_error)

    async def close(self) -> None:
        """Stop recording, write the rest, close the file; idempotent."""
        self._closed = True
        self._stop.set()
        if self._task is not None:
            await self._task  # its last round writes what is left
            self._task = None
        if self._file is not None:
            try:
                await self._file.close()
            except OSError as exc:
                self._failed(exc)
            self._file = None

    async def _flush_loop(self) -> None:
        # Woken by close() rather than cancelled, so a write is never cut in half.
        while True:
            with contextlib.suppress(TimeoutError):
                await asyncio.wait_for(self._stop.wait(), self.flush_period_s)
            await self.flush()
            if self._stop.is_set():
                return

    async def __aenter__(self) -> TlogWriter:
        return await self.start()

    async def __aexit__(
        self,
        exc_type: type[BaseException] | None,
        exc: BaseException | None,
        tb: TracebackType | None,
    ) -> None:
        await self.close()
