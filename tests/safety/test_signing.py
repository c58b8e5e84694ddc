"""MAVLink 2 signing: ``--signing-key FILE`` on ``mavdq fly`` and ``mavdq sim``.

Key files first (the forms MAVProxy and PX4 use), then what the link counts and says
when signatures do not match, then flights over loopback: both signed with one key
(hover passes), and each mismatch ending in one clear line and exit 2.
"""

from __future__ import annotations

import hashlib
import socket
from pathlib import Path

import pytest
from link_harness import (
    check_logs,
    flight_dir,
    fly,
    read_report,
    start_sim,
    stop,
    write_config,
    write_hover,
)
from pymavlink.dialects.v20 import all as mavlink

from mavdq.errors import UserError
from mavdq.link import LinkSettings, MavlinkCodec, MavlinkEndpoint, SigningKey
from mavdq.link.signing import load_secret, secret_from_bytes
from mavdq.sim.autopilot.codec import AutopilotCodec, SigningSetup
from mavdq.sim.process import free_port

PASSPHRASE = "correct horse battery staple"
SECRET = hashlib.sha256(PASSPHRASE.encode()).digest()


# --- key files -------------------------------------------------------------------------


def test_key_files_hold_raw_bytes_hex_or_a_mavproxy_passphrase(tmp_path: Path) -> None:
    raw = bytes(range(32))
    assert secret_from_bytes(raw, "f") == raw
    assert secret_from_bytes((raw.hex() + "\n").encode(), "f") == raw
    # MAVProxy's "signing setup PASSPHRASE": sha256 of the passphrase.
    assert secret_from_bytes(f"{PASSPHRASE}\n".encode(), "f") == SECRET
    thirty_two = "a" * 32
    assert secret_from_bytes(f"{thirty_two}\n".encode(), "f") == hashlib.sha256(b"a" * 32).digest()
    assert secret_from_bytes(thirty_two.encode(), "f") == b"a" * 32  # exactly 32: raw
    with pytest.raises(UserError, match="empty"):
        secret_from_bytes(b"  \n", "f")
    with pytest.raises(UserError, match="32 raw bytes, 64 hex digits or a text passphrase"):
        secret_from_bytes(bytes(range(128, 168)), "f")
    with pytest.raises(UserError, match="no such file"):
        load_secret(tmp_path / "missing.key")
    path = tmp_path / "key"
    path.write_text(PASSPHRASE)
    assert load_secret(path) == SECRET


# --- what the link counts ----------------------------------------------------------------


class _Wire:
    """The smallest Transport: the test hands bytes to the endpoint's receiver."""

    def __init__(self) -> None:
        self.receiver = None
        self.sent: list[bytes] = []

    def send(self, data: bytes) -> None:
        self.sent.append(data)

    def set_receiver(self, callback) -> None:
        self.receiver = callback

    def close(self) -> None:
        pass


def _heartbeat(codec: MavlinkCodec) -> bytes:
    msg = mavlink.MAVLink_heartbeat_message(
        mavlink.MAV_TYPE_QUADROTOR, mavlink.MAV_AUTOPILOT_PX4, 0, 0, 3, 3
    )
    return codec.encode(msg)


async def test_a_signing_endpoint_rejects_and_counts_what_is_not_signed_with_its_key(
    settings: LinkSettings,
) -> None:
    wire = _Wire()
    endpoint = MavlinkEndpoint(
        wire, settings, name="test", codec=MavlinkCodec(signing=SigningKey(SECRET))
    )
    heard: list[str] = []
    endpoint.subscribe("*", lambda m, t: heard.append(m.get_type()))
    autopilot = MavlinkCodec(1, 1)
    wire.receiver(_heartbeat(autopilot))  # unsigned
    assert endpoint.stats.unsigned_rejected == 1 and heard == []
    assert "unsigned messages were rejected" in endpoint.signing_hint()
    wire.receiver(_heartbeat(MavlinkCodec(1, 1, signing=SigningKey(bytes(32)))))  # other key
    assert endpoint.stats.bad_signatures == 1 and heard == []
    assert "wrong signature" in endpoint.signing_hint()
    radio = mavlink.MAVLink_radio_status_message(200, 190, 100, 10, 10, 0, 0)
    wire.receiver(autopilot.encode(radio))  # radios cannot sign: let through, as MAVProxy does
    wire.receiver(_heartbeat(MavlinkCodec(1, 1, signing=SigningKey(SECRET))))
    assert heard == ["RADIO_STATUS", "HEARTBEAT"]
    assert endpoint.stats.parse_errors == 0
    endpoint.send_heartbeat()
    assert wire.sent[-1][2] & mavlink.MAVLINK_IFLAG_SIGNED


def _mavlink1_heartbeats(count: int) -> list[bytes]:
    """MAVLink 1 HEARTBEATs with consecutive sequence numbers (odd ones set the bit a
    MAVLink 2 frame's signed flag sits on)."""
    vehicle = mavlink.MAVLink(None, srcSystem=1, srcComponent=1)
    frames = []
    for seq in range(count):
        vehicle.seq = seq
        msg = mavlink.MAVLink_heartbeat_message(
            mavlink.MAV_TYPE_QUADROTOR, mavlink.MAV_AUTOPILOT_ARDUPILOTMEGA, 0, 0, 3, 3
        )
        frames.append(bytes(msg.pack(vehicle, force_mavlink1=True)))
    return frames


async def test_mavlink1_on_a_signing_link_is_unsigned_not_a_wrong_key(
    settings: LinkSettings,
) -> None:
    """ArduPilot with SERIALn_PROTOCOL 1, or an old radio: nothing it sends can be signed,
    and the hint says so instead of blaming the key."""
    wire = _Wire()
    endpoint = MavlinkEndpoint(
        wire, settings, name="test", codec=MavlinkCodec(signing=SigningKey(SECRET))
    )
    for frame in _mavlink1_heartbeats(10):
        wire.receiver(frame)
    stats = endpoint.stats
    assert (stats.bad_signatures, stats.unsigned_rejected, stats.mavlink1_rejected) == (0, 10, 10)
    assert "MAVLink 1 messages were rejected" in endpoint.signing_hint()
    assert "does not match" not in endpoint.signing_hint()


def test_the_mock_counts_mavlink1_as_unsigned() -> None:
    codec = AutopilotCodec(signing=SigningSetup(SECRET, initial_timestamp=1))
    for frame in _mavlink1_heartbeats(10):
        codec.decode(frame)
    assert (codec.unsigned_rejected, codec.bad_signatures) == (10, 0)


async def test_an_unsigned_endpoint_notices_a_signing_autopilot(settings: LinkSettings) -> None:
    wire = _Wire()
    endpoint = MavlinkEndpoint(wire, settings, name="test")
    wire.receiver(_heartbeat(MavlinkCodec(1, 1, signing=SigningKey(SECRET))))
    assert endpoint.target is not None and endpoint.stats.signed_heartbeats == 1
    assert "pass --signing-key FILE" in endpoint.signing_hint()


def test_the_mock_counts_what_it_rejects() -> None:
    codec = AutopilotCodec(signing=SigningSetup(SECRET, initial_timestamp=1))
    client = MavlinkCodec()
    codec.decode(_heartbeat(client))
    codec.decode(_heartbeat(MavlinkCodec(signing=SigningKey(bytes(32)))))
    (ok,) = codec.decode(_heartbeat(MavlinkCodec(signing=SigningKey(SECRET))))
    assert ok.get_type() == "HEARTBEAT"
    assert (codec.unsigned_rejected, codec.bad_signatures) == (1, 1)


@pytest.fixture
def settings() -> LinkSettings:
    from mavdq.link import load_link_settings

    return load_link_settings(Path(__file__).resolve().parents[1] / "link" / "link_test.yaml")


# --- flights over loopback ------------------------------------------------------------------


def _key(tmp_path: Path, name: str, text: str) -> Path:
    path = tmp_path / name
    path.write_text(text + "\n")
    return path


def _fly_signed(tmp_path: Path, sim_key: Path | None, fly_key: Path | None, hover_s: float):
    port = free_port(socket.SOCK_DGRAM)
    sim_args = ("--signing-key", str(sim_key)) if sim_key else ()
    fly_args = ("--signing-key", str(fly_key)) if fly_key else ()
    config = write_config(tmp_path, link={"target_timeout_s": 3.0})
    proc, ready = start_sim(tmp_path, f"udpout:127.0.0.1:{port}", *sim_args)
    try:
        done = fly(
            tmp_path,
            write_hover(tmp_path, hover_s=hover_s, config=config),
            f"udpin:127.0.0.1:{port}",
            "--quiet",
            *fly_args,
        )
    finally:
        sim_err = stop(proc)
    return done, ready, sim_err


@pytest.mark.realtime
def test_both_signed_with_one_key_fly_the_hover(tmp_path: Path) -> None:
    key = _key(tmp_path, "vehicle.key", PASSPHRASE)
    done, ready, sim_err = _fly_signed(tmp_path, key, key, hover_s=3.0)
    assert done.returncode == 0, done.stderr + done.stdout
    assert "seed 0, signed)" in ready
    report = read_report(tmp_path)
    assert report["passed"] and report["link"]["unsigned_rejected"] == 0
    assert report["link"]["bad_signatures"] == 0
    assert "rejected 0 unsigned and 0 wrongly signed" in sim_err
    _, messages = check_logs(flight_dir(tmp_path), report)
    signed = {m.get_srcSystem() for m in messages if m._header.incompat_flags & 1}
    assert signed == {1, 255}  # both ways
    assert all(m._header.incompat_flags & 1 for m in messages)


def _one_line(stderr: str) -> str:
    lines = stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("mavdq: error: "), stderr
    assert "Traceback" not in stderr
    return lines[0]


@pytest.mark.realtime
def test_mavdq_signed_against_an_unsigned_autopilot_is_a_clear_error(tmp_path: Path) -> None:
    key = _key(tmp_path, "vehicle.key", PASSPHRASE)
    done, _, _ = _fly_signed(tmp_path, None, key, hover_s=3.0)
    assert done.returncode == 2
    line = _one_line(done.stderr)
    assert "no autopilot HEARTBEAT" in line and "unsigned messages were rejected" in line


@pytest.mark.realtime
def test_a_signing_autopilot_rejects_unsigned_mavdq(tmp_path: Path) -> None:
    key = _key(tmp_path, "vehicle.key", PASSPHRASE)
    done, _, sim_err = _fly_signed(tmp_path, key, None, hover_s=3.0)
    assert done.returncode == 2
    line = _one_line(done.stderr)
    assert "the autopilot signs its messages" in line and "--signing-key FILE" in line
    rejected = int(sim_err.split("signing rejected ")[1].split()[0])
    assert rejected > 0  # the mock refused what mavdq sent unsigned


@pytest.mark.realtime
def test_a_wrong_key_is_a_clear_error_and_rejected_both_ways(tmp_path: Path) -> None:
    right = _key(tmp_path, "right.key", PASSPHRASE)
    wrong = _key(tmp_path, "wrong.key", "not the vehicle's passphrase")
    done, _, sim_err = _fly_signed(tmp_path, right, wrong, hover_s=3.0)
    assert done.returncode == 2
    line = _one_line(done.stderr)
    assert "wrong signature" in line and "--signing-key does not match" in line
    wrongly = int(sim_err.split(" unsigned and ")[1].split()[0])
    assert wrongly > 0  # and the mock refused what mavdq signed with the wrong key
