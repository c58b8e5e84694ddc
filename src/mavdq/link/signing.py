"""MAVLink 2 signing keys read from a file, in the forms the MAVLink tools already use.

``--signing-key FILE`` (``mavdq fly`` and ``mavdq sim``) reads one of:

* exactly 32 bytes: the raw secret, as PX4 keeps it on its SD card
  (PX4 src/modules/mavlink/mavlink_sign_control.h, ``mavlink-signing-key.bin``);
* 64 hexadecimal digits (surrounding whitespace ignored): the same secret as text;
* anything else: a passphrase (UTF-8, surrounding whitespace stripped), hashed with
  SHA-256 into the 32-byte secret exactly as MAVProxy's ``signing setup PASSPHRASE`` and
  ``signing key PASSPHRASE`` do (MAVProxy/modules/mavproxy_signing.py
  ``passphrase_to_key``), so a vehicle keyed from MAVProxy flies with a file holding
  the same passphrase. A passphrase of exactly 32 bytes must end with a newline, or it
  is read as a raw key.

Unsigned messages are rejected except ``RADIO_STATUS`` and ``RADIO``, which telemetry
radios inject and cannot sign (ArduPilot libraries/GCS_MAVLink/GCS_Signing.cpp
``accept_unsigned_callback``; MAVProxy ``allow_unsigned``).

A signed packet is checked as the MAVLink C library checks it (mavlink_helpers.h
``mavlink_signature_check``, which PX4 and ArduPilot run): the signature first, then the
timestamp against its stream's, which only a genuine packet moves on. pymavlink's own
``check_signature`` stores the timestamp before it compares the signature, so one
forged packet with a far-future timestamp made every genuine packet of that stream
after it a replay (:class:`VerifyingMAVLink`).
"""

from __future__ import annotations

import hashlib
import hmac
import string
import time
from pathlib import Path

from pymavlink.dialects.v20 import all as mavlink

from mavdq.errors import UserError

SECRET_BYTES = 32
SIGNING_EPOCH_S = 1420070400.0
"""MAVLink 2 signing timestamps count 10 µs units since 2015-01-01 00:00 UTC
(https://mavlink.io/en/guide/message_signing.html)."""
UNSIGNED_ALLOWED = frozenset({mavlink.MAVLINK_MSG_ID_RADIO_STATUS, mavlink.MAVLINK_MSG_ID_RADIO})
NEW_STREAM_BEHIND = 6000 * 1000
"""how far behind our own timestamp (10 µs units: one minute) a stream heard for the
first time may start (mavlink_helpers.h ``mavlink_signature_check``, as pymavlink)"""
SIGNATURE_BYTES = 6
"""the signature proper: the first 48 bits of the SHA-256, the block's last six bytes"""


def is_signed_frame(frame: bytes | bytearray) -> bool:
    """A MAVLink 2 frame with its signed flag set. (Byte 2 is a MAVLink 2 frame's
    incompatibility flags; in a MAVLink 1 frame it is the sequence number.)"""
    return (
        len(frame) > 2
        and frame[0] == mavlink.PROTOCOL_MARKER_V2
        and bool(frame[2] & mavlink.MAVLINK_IFLAG_SIGNED)
    )


def is_mavlink1_frame(frame: bytes | bytearray) -> bool:
    """A MAVLink 1 frame, which cannot be signed."""
    return len(frame) > 0 and frame[0] == mavlink.PROTOCOL_MARKER_V1


def signing_timestamp(unix_time_s: float | None = None) -> int:
    """The signing timestamp for a UNIX time (now by default), in 10 µs units."""
    now = time.time() if unix_time_s is None else unix_time_s
    return max(0, int((now - SIGNING_EPOCH_S) * 100_000))


def accept_unsigned(_mav: object, msg_id: int) -> bool:
    """pymavlink's ``allow_unsigned_callback``: only what radios inject passes unsigned."""
    return msg_id in UNSIGNED_ALLOWED


def passphrase_to_secret(passphrase: str) -> bytes:
    """MAVProxy's ``passphrase_to_key``: SHA-256 of the passphrase's UTF-8 bytes."""
    return hashlib.sha256(passphrase.encode("utf-8")).digest()


def secret_from_bytes(data: bytes, source: str) -> bytes:
    """The 32-byte secret a key file's contents stand for (module docstring)."""
    if len(data) == SECRET_BYTES:
        return data
    try:
        text = data.decode("utf-8").strip()
    except UnicodeDecodeError:
        raise UserError(
            f"{source}: a signing key file holds 32 raw bytes, 64 hex digits or a text "
            f"passphrase; got {len(data)} bytes of binary data"
        ) from None
    if not text:
        raise UserError(f"{source}: the signing key file is empty")
    if len(text) == 2 * SECRET_BYTES and all(c in string.hexdigits for c in text):
        return bytes.fromhex(text)
    return passphrase_to_secret(text)


def load_secret(path: str | Path) -> bytes:
    """Read ``--signing-key FILE``; a missing or unreadable file is a one-line UserError."""
    try:
        data = Path(path).read_bytes()
    except FileNotFoundError:
        raise UserError(f"--signing-key {path}: no such file") from None
    except OSError as exc:
        raise UserError(f"--signing-key {path}: cannot read: {exc.strerror}") from None
    return secret_from_bytes(data, f"--signing-key {path}")


class VerifyingMAVLink(mavlink.MAVLink):  # type: ignore[misc]  # (pymavlink is Any to mypy)
    """pymavlink's MAVLink whose received signatures are checked before their timestamps
    count (the module docstring): mavdq's link and the mock's both parse with it."""

    def check_signature(self, msgbuf: bytearray, srcSystem: int, srcComponent: int) -> bool:
        return check_signature(self.signing, msgbuf, srcSystem, srcComponent)


def check_signature(
    signing: mavlink.MAVLinkSigning, frame: bytearray, src_system: int, src_component: int
) -> bool:
    """Whether the signed ``frame`` is genuine and new: its signature matches the key, and
    its timestamp is past its stream's ((link id, system, component)) or, for a stream
    not heard yet, at most :data:`NEW_STREAM_BEHIND` behind ours. Only then do the
    stream's timestamp and ours move on to it."""
    secret = signing.secret_key
    assert secret is not None  # (pymavlink checks only with a key set)
    digest = hashlib.sha256(secret + bytes(frame[:-SIGNATURE_BYTES])).digest()
    if not hmac.compare_digest(digest[:SIGNATURE_BYTES], bytes(frame[-SIGNATURE_BYTES:])):
        return False
    link_id = frame[-13]
    timestamp = int.from_bytes(frame[-12:-SIGNATURE_BYTES], "little")
    stream = (link_id, src_system, src_component)
    last = signing.stream_timestamps.get(stream)
    if last is None:
        if timestamp + NEW_STREAM_BEHIND < signing.timestamp:
            return False
    elif timestamp <= last:
        return False  # a replay, or older than what the stream already sent
    signing.stream_timestamps[stream] = timestamp
    signing.timestamp = max(signing.timestamp, timestamp)
    return True
