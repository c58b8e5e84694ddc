"""The link layer against the project's own mock autopilot, in process.

The endpoint runs over a small Transport that feeds the lockstep mock and paces
its virtual clock at a few times wall speed, so the wall-clock timeouts of the link
layer stay meaningful. This checks that both sides read the autopilots' rules alike
(modes, acks, parameter encodings, GUID_OPTIONS).
"""

from __future__ import annotations

import asyncio
import contextlib
from collections.abc import AsyncIterator, Callable

import pytest
from pymavlink.dialects.v20 import all as mavlink

from mavdq.link import CommandRejected, LinkSettings, MavlinkEndpoint, profile_for, request_streams

lockstep = pytest.importorskip("mavdq.sim.lockstep")
autopilot = pytest.importorskip("mavdq.sim.autopilot")

SPEED = 5.0  # virtual seconds per wall second
STEP_S = 0.005


class LockstepTransport:
    """Transport over ``LockstepMock``; a pump task delivers its packets in virtual time."""

    def __init__(self, mock: object) -> None:
        self.mock = mock
        self._receiver: Callable[[bytes], None] = lambda data: None
        self.task: asyncio.Task[None] | None = None

    def send(self, data: bytes) -> None:
        self.mock.send(data)

    def set_receiver(self, callback: Callable[[bytes], None]) -> None:
        self._receiver = callback

    def close(self) -> None:
        if self.task is not None:
            self.task.cancel()

    async def pump(self) -> None:
        loop = asyncio.get_running_loop()
        wall0, virtual0 = loop.time(), self.mock.now
        while True:
            item = self.mock.next_packet(self.mock.now + STEP_S)
            if item is not None:
                self._receiver(item[1])
            ahead = (self.mock.now - virtual0) / SPEED - (loop.time() - wall0)
            await asyncio.sleep(max(ahead, 0.0))


@pytest.fixture
def settings(settings: LinkSettings) -> LinkSettings:
    """The link tests' settings with wall-clock margin for the waits that follow the mock.

    The mock runs on a pump paced at SPEED times wall time, in a process a loaded machine
    can stall for longer than the 0.15 s the link tests' failure cases use: a stall there
    is no COMMAND_ACK, not a finding (seen: SET_MESSAGE_INTERVAL timed out with both cores
    busy). What these tests check is the autopilots' rules, so they wait a second.
    """
    return settings.model_copy(
        update={
            "command": settings.command.model_copy(update={"timeout_s": 1.0}),
            "params": settings.params.model_copy(update={"timeout_s": 1.0}),
            "setpoint_stream_timeout_s": 1.0,
        }
    )


@pytest.fixture(params=["px4", "ardupilot"])
async def mock_link(
    request: pytest.FixtureRequest, settings: LinkSettings
) -> AsyncIterator[MavlinkEndpoint]:
    mock = lockstep.LockstepMock(autopilot.build_autopilot(request.param))
    transport = LockstepTransport(mock)
    endpoint = MavlinkEndpoint(
        transport, settings, name=f"mock {request.param}", clock=lambda: mock.now
    )
    transport.task = asyncio.create_task(transport.pump())
    endpoint.start()
    yield endpoint
    await endpoint.close()
    with contextlib.suppress(asyncio.CancelledError):
        await transport.task


async def _until_accepted(action: Callable[[], object], tries: int = 15) -> None:
    """Autopilots refuse arming/modes for a while after boot; try again like a pilot would."""
    for _ in range(tries):
        try:
            await action()
            return
        except CommandRejected:
            await asyncio.sleep(0.2)
    await action()


async def test_streams_params_offboard_arm_land(
    mock_link: MavlinkEndpoint, settings: LinkSettings
) -> None:
    target = await mock_link.wait_target(timeout=3.0)
    profile = profile_for(target.autopilot, settings)
    acks = await request_streams(profile.commands(mock_link), rate_hz=50.0)
    assert all(ack.result == mavlink.MAV_RESULT_ACCEPTED for ack in acks)
    attitude = await mock_link.wait_message("ATTITUDE", timeout=2.0)
    assert attitude.get_srcSystem() == target.system

    problems = await profile.check_params(mock_link)
    if profile.name == "ardupilot":  # the mock ships ArduPilot's defaults: 0 and 3 s
        assert [(p.name, p.actual, p.fix_value) for p in problems] == [
            ("GUID_OPTIONS", 0, 8),
            ("GUID_TIMEOUT", 3.0, settings.ardupilot.guided_timeout_max_s),
        ]
        await profile.fix_params(mock_link, problems)
        problems = await profile.check_params(mock_link)
    assert problems == []

    ready = asyncio.Event()

    async def stream_setpoints() -> None:
        for n in range(100000):
            mock_link.send(
                profile.encode_rate_setpoint(
                    (0.0, 0.0, 0.0),
                    0.0,
                    target_system=target.system,
                    target_component=target.component,
                    time_boot_ms=mock_link.time_boot_ms(),
                )
            )
            if n == 10:
                ready.set()
            await asyncio.sleep(0.02 / SPEED)

    streaming = asyncio.create_task(stream_setpoints())
    try:
        await _until_accepted(lambda: profile.enter_offboard(mock_link, ready))
        await _until_accepted(lambda: profile.arm(mock_link))
        heartbeat = mock_link.target_heartbeat[0]
        assert profile.is_offboard_mode(heartbeat)
        assert heartbeat.base_mode & mavlink.MAV_MODE_FLAG_SAFETY_ARMED
        await profile.land(mock_link)
    finally:
        streaming.cancel()
        with contextlib.suppress(asyncio.CancelledError):
            await streaming
    assert mock_link.stats.parse_errors == 0
