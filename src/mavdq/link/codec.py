"""MAVLink 2 framing: the one place where the parser, the encoder and signing are set up.

The dialect is pymavlink's ``all`` (ardupilotmega + development, so PX4's
``CURRENT_MODE`` decodes too). Import ``mavlink`` from here for message classes and
constants, so every part of mavdq speaks the same dialect.
"""

from __future__ import annotations

from dataclasses import dataclass

from pymavlink.dialects.v20 import all as mavlink

from mavdq.link.signing import accept_unsigned, signing_timestamp

GCS_SYSTEM_ID = 255
GCS_COMPONENT_ID = mavlink.MAV_COMP_ID_MISSIONPLANNER  # 190, as QGroundControl/MAVProxy use


@dataclass(frozen=True, slots=True)
class SigningKey:
    """A 32-byte MAVLink 2 signing secret and the link id we sign with."""

    secret: bytes
    link_id: int = 0

    def __post_init__(self) -> None:
        if len(self.secret) != 32:
            raise ValueError(f"a MAVLink 2 signing key has 32 bytes, got {len(self.secret)}")
        if not 0 <= self.link_id <= 255:
            raise ValueError(f"link_id must be 0..255, got {self.link_id}")


class MavlinkCodec:
    """Bytes to messages and messages to bytes, with pymavlink doing the framing.

    Encoding packs the message once (``msg.pack``) and hands back the raw bytes; the
    sequence number advances here, so it counts exactly the packets we produced.
    """

    def __init__(
        self,
        src_system: int = GCS_SYSTEM_ID,
        src_component: int = GCS_COMPONENT_ID,
        signing: SigningKey | None = None,
    ) -> None:
        self.mav = mavlink.MAVLink(file=None, srcSystem=src_system, srcComponent=src_component)
        self.mav.robust_parsing = True  # garbage becomes BAD_DATA, never an exception
        if signing is not None:
            self._enable_signing(signing)

    def _enable_signing(self, key: SigningKey) -> None:
        signing = self.mav.signing
        signing.secret_key = key.secret
        signing.link_id = key.link_id
        signing.sign_outgoing = True
        signing.timestamp = signing_timestamp()
        # Unsigned packets are rejected as BAD_DATA, except what radios inject (RADIO_STATUS).
        signing.allow_unsigned_callback = accept_unsigned

    @property
    def signing(self) -> bool:
        return self.mav.signing.sign_outgoing

    def encode(self, msg: mavlink.MAVLink_message) -> bytes:
        signing = self.mav.signing
        if signing.sign_outgoing:
            # pymavlink only adds 1 per packet; keep up with the wall clock, or after a
            # minute a peer that joins late rejects our timestamps as too old.
            signing.timestamp = max(signing.timestamp, signing_timestamp())
        data = msg.pack(self.mav)
        self.mav.seq = (self.mav.seq + 1) % 256
        return data

    def decode(self, data: bytes) -> list[mavlink.MAVLink_message]:
        """Every complete packet in ``data`` (partial ones wait for the next call)."""
        return parse_stream(self.mav, data)


def parse_stream(mav: mavlink.MAVLink, data: bytes) -> list[mavlink.MAVLink_message]:
    """``mav.parse_buffer(data)`` for a stream, without keeping what it has parsed.

    pymavlink frees what it parsed only when a read ends on a packet boundary; a serial
    or TCP stream whose reads never do would keep every byte it ever received (found by
    tests/safety/test_fuzz_link.py). Only the unparsed tail is kept.
    """
    messages = mav.parse_buffer(data) or []
    if mav.buf_index:
        del mav.buf[: mav.buf_index]
        mav.buf_index = 0
    return messages
