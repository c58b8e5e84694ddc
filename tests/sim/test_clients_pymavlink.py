"""pymavlink's mavutil, third-party client code, against the real-time mock on loopback.

PX4 flavour over UDP (the mock sends to the client's port, as PX4 SITL sends to 14540),
ArduPilot flavour over TCP (the mock listens, as SITL's SERIAL0 on 5760). Ports are
ephemeral so tests can run side by side; every wait has a timeout.
"""

from __future__ import annotations

import asyncio
import contextlib
import socket
import threading
import time
from collections.abc import Callable, Iterator
from typing import Any

import pytest
from pymavlink import mavutil

from loopback_names import resolve_localhost_to_ipv6_first
from mavdq.sim.autopilot import create_autopilot, load_autopilot_config
from mavdq.sim.physics import Plant, load_mock_config
from mavdq.sim.server import SimServer, parse_listen_address

pytestmark = pytest.mark.realtime  # pymavlink against the mock served in real time

R = mavutil.mavlink
READY_S = 0.5  # estimator delay for these tests (the shipped default is longer)


def free_udp_port() -> int:
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


def make_autopilot(flavour: str) -> Any:
    config = load_autopilot_config()
    section = config.flavour(flavour).model_copy(update={"estimator_ready_s": READY_S})  # type: ignore[arg-type]
    config = config.model_copy(update={flavour: section})
    plant = Plant(load_mock_config("configs/mock-x650.yaml", scenario="default"), seed=0)
    return create_autopilot(flavour, plant, config)  # type: ignore[arg-type]


@contextlib.contextmanager
def running_sim(flavour: str, url: str) -> Iterator[SimServer]:
    """The real-time runner in its own thread and event loop, as ``mavdq sim`` runs it."""
    server = SimServer(make_autopilot(flavour), parse_listen_address(url))
    started = threading.Event()
    loop = asyncio.new_event_loop()
    errors: list[BaseException] = []

    def main() -> None:
        async def serve() -> None:
            await server.start()
            started.set()
            await server.wait()

        try:
            loop.run_until_complete(serve())
        except BaseException as exc:  # surfaced below
            errors.append(exc)
            started.set()

    thread = threading.Thread(target=main, daemon=True)
    thread.start()
    assert started.wait(5.0), "sim server did not start"
    assert not errors, errors
    try:
        yield server
    finally:
        asyncio.run_coroutine_threadsafe(server.stop(), loop).result(timeout=5.0)
        thread.join(timeout=5.0)
        loop.close()
        assert not errors, errors


def with_timeout(fn: Callable[[], Any], timeout: float) -> Any:
    """Run a blocking pymavlink call that has no timeout of its own, bounded."""
    result: list[Any] = []
    worker = threading.Thread(target=lambda: result.append(fn()), daemon=True)
    worker.start()
    worker.join(timeout)
    assert not worker.is_alive(), f"{getattr(fn, '__name__', fn)} did not return in {timeout} s"
    return result[0] if result else None


def wait_ack(
    conn: Any, command: int, timeout: float = 3.0, between: Callable[[], None] | None = None
) -> Any:
    end = time.monotonic() + timeout
    while time.monotonic() < end:
        if between is not None:
            between()
        msg = conn.recv_match(type="COMMAND_ACK", blocking=True, timeout=0.05)
        if msg is not None and msg.command == command:
            return msg
    raise AssertionError(f"no COMMAND_ACK for {command} within {timeout} s")


def arm_when_ready(
    conn: Any, timeout: float = 5.0, between: Callable[[], None] | None = None
) -> None:
    """Like a pilot: try to arm until the autopilot accepts (it refuses before it is ready)."""
    end = time.monotonic() + timeout
    while time.monotonic() < end:
        conn.arducopter_arm()
        if (
            wait_ack(conn, R.MAV_CMD_COMPONENT_ARM_DISARM, between=between).result
            == R.MAV_RESULT_ACCEPTED
        ):
            return
        time.sleep(0.2)
    raise AssertionError("arming was never accepted")


def mode_when_ready(
    conn: Any, mode: str, timeout: float = 5.0, between: Callable[[], None] | None = None
) -> None:
    """Like a pilot: ask for ``mode`` until the autopilot accepts it. The mock runs on the
    wall clock in a thread of this process: on a loaded machine it may take longer than
    its nominal boot time to be ready."""
    end = time.monotonic() + timeout
    while time.monotonic() < end:
        conn.set_mode(mode)
        if wait_ack(conn, R.MAV_CMD_DO_SET_MODE, between=between).result == R.MAV_RESULT_ACCEPTED:
            return
        time.sleep(0.1)
    raise AssertionError(f"{mode} was never accepted")


def test_px4_over_udp_wait_heartbeat_offboard_and_arm() -> None:
    port = free_udp_port()
    with running_sim("px4", f"udpout:127.0.0.1:{port}"):
        conn = mavutil.mavlink_connection(
            f"udpin:127.0.0.1:{port}", source_system=255, source_component=190
        )
        try:
            hb = conn.wait_heartbeat(timeout=5)
            assert hb is not None and hb.autopilot == R.MAV_AUTOPILOT_PX4
            assert conn.target_system == 1

            def setpoint() -> None:  # PX4 arms in OFFBOARD only with a setpoint stream
                conn.mav.set_attitude_target_send(
                    0, 1, 1, 128, [1.0, 0.0, 0.0, 0.0], 0.0, 0.0, 0.0, 0.0
                )

            conn.set_mode("OFFBOARD")  # disarmed, PX4 takes the mode without one...
            assert wait_ack(conn, R.MAV_CMD_DO_SET_MODE).result == R.MAV_RESULT_ACCEPTED
            conn.arducopter_arm()  # ...and refuses the arming
            refused = wait_ack(conn, R.MAV_CMD_COMPONENT_ARM_DISARM).result
            assert refused == R.MAV_RESULT_TEMPORARILY_REJECTED
            for _ in range(10):
                setpoint()
                conn.recv_match(blocking=True, timeout=0.05)
            mode_when_ready(conn, "OFFBOARD", between=setpoint)  # once it sees the stream
            end = time.monotonic() + 2.0
            while conn.flightmode != "OFFBOARD" and time.monotonic() < end:
                setpoint()
                conn.recv_match(type="HEARTBEAT", blocking=True, timeout=0.05)
            assert conn.flightmode == "OFFBOARD"

            arm_when_ready(conn, between=setpoint)
            with_timeout(conn.motors_armed_wait, 3.0)
            assert conn.motors_armed()
        finally:
            conn.close()


def test_ardupilot_over_tcp_wait_heartbeat_guided_and_arm() -> None:
    with running_sim("ardupilot", "tcp:127.0.0.1:0") as server:
        assert server.address is not None
        conn = mavutil.mavlink_connection(
            f"tcp:127.0.0.1:{server.address[1]}", source_system=255, source_component=190
        )
        try:
            hb = conn.wait_heartbeat(timeout=5)
            assert hb is not None and hb.autopilot == R.MAV_AUTOPILOT_ARDUPILOTMEGA
            assert conn.flightmode == "STABILIZE"
            time.sleep(READY_S + 0.2)  # GUIDED needs the position estimate
            mode_when_ready(conn, "GUIDED")
            end = time.monotonic() + 2.5
            while conn.flightmode != "GUIDED" and time.monotonic() < end:
                conn.recv_match(type="HEARTBEAT", blocking=True, timeout=0.2)
            assert conn.flightmode == "GUIDED"
            arm_when_ready(conn)
            with_timeout(conn.motors_armed_wait, 3.0)
            assert conn.motors_armed()
            conn.mav.command_long_send(1, 1, R.MAV_CMD_NAV_TAKEOFF, 0, 0, 0, 0, 0, 0, 0, 2.0)
            assert wait_ack(conn, R.MAV_CMD_NAV_TAKEOFF).result == R.MAV_RESULT_ACCEPTED
        finally:
            conn.close()


def test_ardupilot_serves_one_client_at_a_time() -> None:
    with running_sim("ardupilot", "tcp:127.0.0.1:0") as server:
        assert server.address is not None
        port = server.address[1]
        first = mavutil.mavlink_connection(f"tcp:127.0.0.1:{port}", source_system=255)
        try:
            assert first.wait_heartbeat(timeout=5) is not None
            with socket.create_connection(("127.0.0.1", port), timeout=2.0) as second:
                second.settimeout(2.0)
                assert second.recv(1024) == b""  # closed at once: SERIAL0 is taken
            assert first.wait_heartbeat(timeout=3) is not None  # the first keeps its link
        finally:
            first.close()


def test_udpin_endpoint_answers_whoever_talks_first() -> None:
    with running_sim("px4", "udpin:127.0.0.1:0") as server:
        assert server.address is not None
        conn = mavutil.mavlink_connection(
            f"udpout:127.0.0.1:{server.address[1]}", source_system=255, source_component=190
        )
        try:
            conn.mav.heartbeat_send(R.MAV_TYPE_GCS, R.MAV_AUTOPILOT_INVALID, 0, 0, 0)
            hb = conn.wait_heartbeat(timeout=5)
            assert hb is not None and hb.autopilot == R.MAV_AUTOPILOT_PX4
        finally:
            conn.close()


async def test_udpin_localhost_listens_on_ipv4_as_the_client_resolves_it(
    monkeypatch: pytest.MonkeyPatch,
) -> None:
    """With ``::1`` listed first for ``localhost`` (Debian's and Fedora's /etc/hosts), the
    mock still binds 127.0.0.1, where ``mavdq fly --connect udpout:localhost:PORT`` and
    pymavlink send."""
    resolve_localhost_to_ipv6_first(monkeypatch)
    server = SimServer(make_autopilot("px4"), parse_listen_address("udpin:localhost:0"))
    await server.start()
    try:
        assert server.address is not None and server.address[0] == "127.0.0.1"
    finally:
        await server.stop()
