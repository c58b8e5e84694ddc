"""Fuzzing the receive path: random and mutated MAVLink byte streams, and random
well-formed messages, into ``MavlinkEndpoint`` → ``StateAssembler`` → ``ControlLoop``.

Whatever arrives: nothing raises (no subscriber fails), nothing hangs (hypothesis'
deadline guards each example), memory stays bounded (the parser's buffer, and the
heap under tracemalloc), the held state stays finite and within the ``samples:``
limits, and every setpoint that reaches the sink is finite and within the config's
limits. The transport is in memory, so the bytes reach the endpoint exactly as drawn
(split into reads at random places, as a serial port or TCP delivers them).
"""

from __future__ import annotations

import asyncio
import copy
import functools
import math
import random
import struct
import tracemalloc
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from pathlib import Path
from typing import Any

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from pymavlink.dialects.v20 import all as mavlink

from mavdq.config import load_controller_config
from mavdq.control.decoupled import DecoupledController
from mavdq.control.types import RateSetpoint, Reference, Setpoint
from mavdq.link import MavlinkEndpoint
from mavdq.service.loop import ControlLoop
from mavdq.service.state import StateAssembler

PROFILE = settings.get_profile("mavdq-safety")
REPO = Path(__file__).resolve().parents[2]
X650 = load_controller_config(REPO / "configs/x650.yaml")
LIMITS = X650.limits
MAX_FRAME = 280  # MAVLink 2: 10 header + 255 payload + 2 CRC + 13 signature
# Built once: each rig flies a copy, as new as a fresh DecoupledController(X650), without
# paying for the discretisation in every example.
CONTROLLER = DecoupledController(X650)


class MemoryTransport:
    """The endpoint's Transport in memory: ``feed`` is a read from the wire."""

    def __init__(self) -> None:
        self.receiver: Callable[[bytes], None] | None = None
        self.sent = 0

    def send(self, data: bytes) -> None:
        self.sent += 1

    def set_receiver(self, callback: Callable[[bytes], None]) -> None:
        self.receiver = callback

    def close(self) -> None:
        pass

    def feed(self, data: bytes) -> None:
        assert self.receiver is not None
        self.receiver(data)


class CheckedSink:
    """The loop's setpoint sink: records every setpoint that breaks a limit."""

    def __init__(self) -> None:
        self.count = 0
        self.bad: list[Setpoint] = []
        self._rp = math.radians(LIMITS.roll_pitch_rate_dps) + 1e-9
        self._yr = math.radians(LIMITS.yaw_rate_dps) + 1e-9

    def __call__(self, setpoint: Setpoint) -> None:
        self.count += 1
        ok = isinstance(setpoint, RateSetpoint)
        if ok:
            p, q, r = setpoint.body_rates
            t = setpoint.thrust
            ok = (
                all(math.isfinite(v) for v in (p, q, r, t))
                and abs(p) <= self._rp
                and abs(q) <= self._rp
                and abs(r) <= self._yr
                and LIMITS.thrust_min - 1e-9 <= t <= LIMITS.thrust_max + 1e-9
            )
        if not ok:
            self.bad.append(setpoint)


class Rig:
    """Endpoint, state assembly and a flying control loop, wired as a flight wires them."""

    def __init__(self) -> None:
        self.transport = MemoryTransport()
        clock = asyncio.get_running_loop().time
        self.endpoint = MavlinkEndpoint(self.transport, X650.link, name="fuzz", clock=clock)
        self.state = StateAssembler(1, X650.samples, target_component=1)
        self.sink = CheckedSink()
        self.loop = ControlLoop(
            copy.deepcopy(CONTROLLER),
            self.state,
            self.sink,
            telemetry_timeout_s=X650.failsafe.telemetry_timeout_s,
        )
        self.endpoint.subscribe("ATTITUDE", self.loop.on_attitude)
        self.endpoint.subscribe("LOCAL_POSITION_NED", self.loop.on_local_position)
        autopilot = mavlink.MAVLink(None, srcSystem=1, srcComponent=1)
        self.transport.feed(
            mavlink.MAVLink_local_position_ned_message(100, 0, 0, -1, 0, 0, 0).pack(autopilot)
        )
        self.transport.feed(mavlink.MAVLink_attitude_message(100, 0, 0, 0, 0, 0, 0).pack(autopilot))
        assert self.state.complete
        here = Reference(position=(0.0, 0.0, -1.0))
        self.loop.fly(lambda t: ("hold", here))
        self.loop.ground_hold = False
        self.sink.count, self.sink.bad = 0, []  # idle's zero thrust was right on the ground

    def feed(self, chunks: list[bytes]) -> None:
        codec = self.endpoint.codec.mav
        for chunk in chunks:
            self.transport.feed(chunk)
            assert len(codec.buf) - codec.buf_index <= MAX_FRAME, len(codec.buf)
            assert len(codec.buf) <= MAX_FRAME, "the parser keeps bytes it has parsed"

    def check(self) -> None:
        self.loop.stop()
        assert self.endpoint.stats.callback_errors == 0, "a subscriber raised"
        assert not self.sink.bad, self.sink.bad[:3]
        bounds = self.state.bounds
        if self.state.attitude is not None:
            a = self.state.attitude.values
            assert all(math.isfinite(v) for v in a)
            assert max(map(abs, a[:3])) <= bounds.angle_rad
            assert max(map(abs, a[3:])) <= bounds.body_rate_rad_s
        if self.state.position is not None:
            p = self.state.position.values
            assert all(math.isfinite(v) for v in p)
            assert max(map(abs, p[:3])) <= bounds.position_m
            assert max(map(abs, p[3:])) <= bounds.speed_m_s


@contextmanager
def rig() -> Iterator[Rig]:
    """A fresh rig on a fresh event loop (nothing carries over between examples)."""
    loop = asyncio.new_event_loop()
    asyncio.set_event_loop(loop)
    try:
        made: list[Rig] = []

        async def build() -> None:
            made.append(Rig())

        loop.run_until_complete(build())
        yield made[0]
        loop.run_until_complete(asyncio.sleep(0))
        made[0].check()
    finally:
        asyncio.set_event_loop(None)
        loop.close()


# --- strategies --------------------------------------------------------------------------

_INT_RANGES = {
    "int8_t": (-(2**7), 2**7 - 1),
    "uint8_t": (0, 2**8 - 1),
    "int16_t": (-(2**15), 2**15 - 1),
    "uint16_t": (0, 2**16 - 1),
    "int32_t": (-(2**31), 2**31 - 1),
    "uint32_t": (0, 2**32 - 1),
    "int64_t": (-(2**63), 2**63 - 1),
    "uint64_t": (0, 2**64 - 1),
}
# Telemetry the flight reads, and what it waits on, drawn most often; any message otherwise.
FOCUS = [
    mavlink.MAVLink_attitude_message,
    mavlink.MAVLink_local_position_ned_message,
    mavlink.MAVLink_heartbeat_message,
    mavlink.MAVLink_sys_status_message,
    mavlink.MAVLink_estimator_status_message,
    mavlink.MAVLink_command_ack_message,
    mavlink.MAVLink_param_value_message,
    mavlink.MAVLink_statustext_message,
]
EVERY = sorted(mavlink.mavlink_map.values(), key=lambda cls: cls.id)


def _scalar(kind: str) -> st.SearchStrategy[Any]:
    if kind == "float":
        return st.floats(width=32)
    if kind == "double":
        return st.floats()
    low, high = _INT_RANGES[kind]
    return st.one_of(st.sampled_from([low, high, 0]), st.integers(low, high))


def _field(kind: str, length: int) -> st.SearchStrategy[Any]:
    if kind == "char":  # a char[n] string, or one char
        return st.binary(max_size=length) if length else st.binary(min_size=1, max_size=1)
    if length:
        return st.lists(_scalar(kind), min_size=length, max_size=length)
    return _scalar(kind)


def messages(classes: list[type]) -> st.SearchStrategy[Any]:
    """Well-formed messages of ``classes`` with every field drawn over its whole type."""

    @functools.cache  # one strategy per class, built and validated once, not per draw
    def build(cls: type) -> st.SearchStrategy[Any]:
        # array_lengths follow the wire order (ordered_fieldnames), fieldtypes the XML's.
        lengths = dict(zip(cls.ordered_fieldnames, cls.array_lengths, strict=True))
        fields = [
            _field(kind, lengths[name])
            for name, kind in zip(cls.fieldnames, cls.fieldtypes, strict=True)
        ]
        return st.tuples(*fields).map(lambda values: cls(*values))

    return st.sampled_from(classes).flatmap(build)


ANY_MESSAGE = st.one_of(messages(FOCUS), messages(EVERY))
SOURCES = st.one_of(
    st.just((1, 1)), st.tuples(st.integers(0, 255), st.integers(0, 255))
)  # mostly the target: the state assembly is where it counts


@st.composite
def packets(draw: st.DrawFn, message: st.SearchStrategy[Any] = ANY_MESSAGE) -> bytes:
    msg = draw(message)
    system, component = draw(SOURCES)
    framer = mavlink.MAVLink(None, srcSystem=system, srcComponent=component)
    framer.seq = draw(st.integers(0, 255))
    if msg.id < 256 and draw(st.booleans()):
        try:
            return msg.pack(framer, force_mavlink1=True)
        except struct.error:
            pass  # too long for a MAVLink 1 frame (its length byte): MAVLink 2 it is
    return msg.pack(framer)


@st.composite
def mutated_streams(draw: st.DrawFn) -> list[bytes]:
    """Valid packets, interleaved, then bit flips, truncations, garbage, duplicates,
    deletions; split into reads at random places."""
    parts = draw(st.lists(packets(), min_size=1, max_size=12))
    rng = draw(st.randoms(use_true_random=False))
    rng.shuffle(parts)
    data = bytearray(b"".join(parts))
    for _ in range(draw(st.integers(0, 10))):
        if not data:
            break
        at = rng.randrange(len(data))
        op = draw(st.sampled_from(["flip", "truncate", "garbage", "duplicate", "delete"]))
        if op == "flip":
            data[at] ^= 1 << rng.randrange(8)
        elif op == "truncate":
            del data[at:]
        elif op == "garbage":
            data[at:at] = draw(st.binary(min_size=1, max_size=64))
        elif op == "duplicate":
            data[at:at] = data[at : at + rng.randrange(1, 300)]
        else:
            del data[at : at + rng.randrange(1, 40)]
    return _split(bytes(data), rng)


def _split(data: bytes, rng: random.Random) -> list[bytes]:
    chunks, at = [], 0
    while at < len(data):
        size = rng.choice([1, 2, 7, 28, 64, 300, len(data)])
        chunks.append(data[at : at + size])
        at += size
    return chunks


# --- the properties ------------------------------------------------------------------------


@settings(PROFILE)
@given(data=st.binary(max_size=4096), seed=st.integers(0, 2**16))
def test_random_bytes(data: bytes, seed: int) -> None:
    with rig() as r:
        r.feed(_split(data, random.Random(seed)))


@settings(PROFILE)
@given(chunks=mutated_streams())
def test_mutated_mavlink_streams(chunks: list[bytes]) -> None:
    with rig() as r:
        r.feed(chunks)


@settings(PROFILE)
@given(parts=st.lists(packets(), min_size=1, max_size=30))
def test_random_well_formed_messages(parts: list[bytes]) -> None:
    with rig() as r:
        r.feed(parts)


def _telemetry(time_ms: st.SearchStrategy[int]) -> st.SearchStrategy[Any]:
    """ATTITUDE and LOCAL_POSITION_NED from the target, any float32 in every field."""
    f = st.floats(width=32)
    return st.one_of(
        st.builds(mavlink.MAVLink_attitude_message, time_ms, f, f, f, f, f, f),
        st.builds(mavlink.MAVLink_local_position_ned_message, time_ms, f, f, f, f, f, f),
    )


@settings(PROFILE)
@given(
    telemetry=st.lists(
        _telemetry(st.integers(0, 2**32 - 1) | st.integers(90, 200)), min_size=1, max_size=40
    )
)
def test_any_telemetry_values_reach_only_sane_setpoints(telemetry: list[Any]) -> None:
    """The target's own ATTITUDE/LOCAL_POSITION_NED with any float32 (NaN, inf, 3e38)
    and any time_boot_ms (reordered, duplicated, rebooted): the loop ticks on what is
    taken, and only finite, in-limit setpoints come out."""
    autopilot = mavlink.MAVLink(None, srcSystem=1, srcComponent=1)
    with rig() as r:
        r.feed([msg.pack(autopilot) for msg in telemetry])
        taken = r.loop.stats.ticks - 1  # the idle tick before fly()
        assert r.sink.count == taken  # every tick's setpoint went through the check


@pytest.mark.slow
def test_memory_stays_bounded_over_a_long_hostile_stream() -> None:
    """1.5 MB of mutated traffic, split so that reads seldom end on a packet boundary (the
    case that made pymavlink keep every byte: fixed in MavlinkCodec.decode): the heap
    grows by less than a megabyte and the parser holds at most one frame."""
    rng = random.Random(5)
    framer = mavlink.MAVLink(None, srcSystem=1, srcComponent=1)
    other = mavlink.MAVLink(None, srcSystem=7, srcComponent=42)
    block = bytearray()
    for k in range(400):
        t = 1000 + 10 * k
        source = framer if k % 5 else other
        block += mavlink.MAVLink_attitude_message(t, 0.01, 0.0, 0.1, 0, 0, 0).pack(source)
        block += mavlink.MAVLink_local_position_ned_message(t, 0, 0, -1, 0, 0, 0).pack(source)
        block += mavlink.MAVLink_statustext_message(6, b"fuzz" * 12).pack(framer)
        block += bytes(rng.randrange(256) for _ in range(rng.randrange(0, 20)))
    with rig() as r:
        tracemalloc.start()
        try:
            base, _ = tracemalloc.get_traced_memory()
            sent = 0
            while sent < 1_500_000:
                data = bytearray(block)
                for _ in range(50):
                    data[rng.randrange(len(data))] ^= 1 << rng.randrange(8)
                r.feed([bytes(data[:1]), *_split(bytes(data[1:]), rng)])
                sent += len(data)
                r.state.attitude = None  # let the replayed times be taken again
                r.state.position = None
                current, _ = tracemalloc.get_traced_memory()
                assert current - base < 1_000_000, current - base
        finally:
            tracemalloc.stop()
        assert r.endpoint.stats.packets_in > 10_000 and r.endpoint.stats.parse_errors > 0
