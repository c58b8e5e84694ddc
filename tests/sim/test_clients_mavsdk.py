"""MAVSDK-Python (the native ``mavsdk`` 4.x binding, ``mavsdk.asyncio``) against the PX4 face.

Third-party client code: the mock, run in real time on loopback UDP the way PX4 SITL
sends to its offboard port, must look like a healthy PX4 to MAVSDK, arm, accept
offboard with ``set_attitude_rate``, and its reported attitude must follow the rates.
"""

from __future__ import annotations

import asyncio
import socket
import time
from typing import Any

import pytest
from mavsdk.asyncio import Autopilot, ComponentType, Configuration, Mavsdk
from mavsdk.asyncio.plugins.action import ActionAsync
from mavsdk.asyncio.plugins.offboard import AttitudeRate, OffboardAsync
from mavsdk.asyncio.plugins.telemetry import FlightMode, LandedState, TelemetryAsync

from mavdq.sim.autopilot import create_autopilot, load_autopilot_config
from mavdq.sim.physics import Plant, load_mock_config
from mavdq.sim.server import SimServer, parse_listen_address

pytestmark = pytest.mark.realtime  # MAVSDK against the mock served in real time

READY_S = 0.5
TEST_TIMEOUT_S = 40.0


def free_udp_port() -> int:
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


def make_px4() -> Any:
    config = load_autopilot_config()
    config = config.model_copy(
        update={"px4": config.px4.model_copy(update={"estimator_ready_s": READY_S})}
    )
    plant = Plant(load_mock_config("configs/mock-x650.yaml", scenario="default"), seed=0)
    return create_autopilot("px4", plant, config)


async def _wait_health_all_ok(telemetry: TelemetryAsync) -> None:
    async for ok in telemetry.subscribe_health_all_ok():
        if ok:
            return


async def _wait_landed_state(telemetry: TelemetryAsync, state: LandedState) -> None:
    while (await telemetry.landed_state()) != state:
        await asyncio.sleep(0.05)


async def _roll_rate_response(
    telemetry: TelemetryAsync, offboard: OffboardAsync, roll_deg_s: float, seconds: float
) -> tuple[float, float, float]:
    """Command a roll rate for ``seconds`` of the autopilot's own clock (ATTITUDE's
    time_boot_ms, which a loaded machine cannot stretch); return (roll before, roll
    after, last roll rate) in degrees."""
    start = await telemetry.attitude_euler()
    await offboard.set_attitude_rate(AttitudeRate(roll_deg_s, 0.0, 0.0, 0.62))
    while True:
        await asyncio.sleep(0.02)
        now = await telemetry.attitude_euler()
        if now.timestamp_us - start.timestamp_us >= seconds * 1e6:
            break
    rate = (await telemetry.attitude_angular_velocity_body()).roll_rad_s
    return start.roll_deg, now.roll_deg, rate * 57.29578


async def _fly(port: int) -> None:
    config = Configuration.create_with_component_type(ComponentType.GROUND_STATION)
    async with Mavsdk(config) as sdk:
        await sdk.add_any_connection(f"udpin://127.0.0.1:{port}")
        system = await sdk.first_autopilot(timeout_s=10.0)
        assert system is not None, "MAVSDK found no autopilot"
        assert await system.autopilot_type() == Autopilot.PX4
        assert await system.is_connected()

        telemetry = TelemetryAsync(system)
        action = ActionAsync(system)
        offboard = OffboardAsync(system)

        await asyncio.wait_for(_wait_health_all_ok(telemetry), 15.0)
        health = await telemetry.health()
        assert health.is_gyrometer_calibration_ok and health.is_accelerometer_calibration_ok
        assert health.is_magnetometer_calibration_ok and health.is_local_position_ok
        assert health.is_global_position_ok and health.is_home_position_ok and health.is_armable

        await action.arm()
        await offboard.set_attitude_rate(AttitudeRate(0.0, 0.0, 0.0, 0.7))
        await offboard.start()
        assert await offboard.is_active()
        await asyncio.sleep(1.5)  # climb clear of the ground (on a loaded machine: longer)
        await asyncio.wait_for(_wait_landed_state(telemetry, LandedState.IN_AIR), 10.0)

        before, after, rate = await _roll_rate_response(telemetry, offboard, 25.0, 0.6)
        assert after - before > 8.0, (before, after)  # 25 deg/s for 0.6 s, behind the lag
        assert rate > 15.0
        before, after, rate = await _roll_rate_response(telemetry, offboard, -25.0, 0.6)
        assert after - before < -8.0, (before, after)
        assert rate < -15.0
        await offboard.set_attitude_rate(AttitudeRate(0.0, 0.0, 0.0, 0.6))
        assert await telemetry.flight_mode() == FlightMode.OFFBOARD


async def test_mavsdk_connects_arms_and_flies_offboard_rates() -> None:
    port = free_udp_port()
    server = SimServer(make_px4(), parse_listen_address(f"udpout:127.0.0.1:{port}"))
    await server.start()
    started = time.monotonic()
    try:
        await asyncio.wait_for(_fly(port), TEST_TIMEOUT_S)
    finally:
        await server.stop()
    assert server.runner.stats.packets_received > 0
    assert time.monotonic() - started < TEST_TIMEOUT_S
