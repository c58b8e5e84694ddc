"""The flight's backend through MAVSDK's telemetry and offboard plugins instead of mavdq's
own link (``mavdq fly --backend mavsdk``, PX4 only).

ATTITUDE and LOCAL_POSITION_NED arrive as MAVSDK callbacks (:mod:`mavdq.link.mavsdk`),
setpoints leave through ``set_attitude_rate`` on every tick (MAVSDK also resends the
last one at 20 Hz by itself). The reported latency runs from MAVSDK's attitude
callback to ``set_attitude_rate`` returning.

MAVSDK owns its sockets, so it cannot fly the built-in mock's virtual clock: fly it
against ``mavdq sim --autopilot px4`` (real time), PX4 SITL or a vehicle.
"""

from __future__ import annotations

import asyncio
import contextlib
import dataclasses
import time
from collections.abc import Callable, Iterator
from typing import Any, TypeVar

import mavsdk
from mavsdk import LogLevel, log_subscribe, log_unsubscribe
from mavsdk.plugins.telemetry import FlightMode

from mavdq.config.schema import ControllerConfig
from mavdq.control.types import RateSetpoint, Setpoint
from mavdq.link.errors import LinkError
from mavdq.link.mavsdk.messages import AttitudeSample, PositionSample, attitude_rate
from mavdq.link.mavsdk.vehicle import MavsdkVehicle, Watched
from mavdq.link.profiles.base import ParamProblem
from mavdq.link.profiles.px4 import COM_OF_LOSS_T, Px4Profile, offboard_loss_problem
from mavdq.preflight.readiness import PREARM_FAILING
from mavdq.service.backend import FlightEvents, Target, Unsubscribe
from mavdq.service.loop import ControlLoop, LoopStats, SetpointSink
from mavdq.service.report import percentile_ms
from mavdq.service.state import StateAssembler

T = TypeVar("T")

REFUSED_OPTIONS = {
    "--resume": "mavdq's link watch needs the autopilot's HEARTBEATs, which MAVSDK keeps to "
    "itself (it drops the system after 3 s of silence on its own)",
    "--signing-key": "MAVSDK frames and sends the packets itself, so mavdq cannot sign them",
}
"""What the MAVSDK backend cannot do, and why (one line each)."""


def backend_refusal(
    *,
    autopilot: str | None,
    builtin_mock: bool,
    input_level: str,
    config_path: str,
    resume: bool,
    signing: bool,
) -> str:
    """Why the MAVSDK backend cannot fly this ("" when it can)."""
    if autopilot == "ardupilot":
        return "--backend mavsdk flies PX4 only; for ArduPilot use --backend pymavlink"
    if builtin_mock:
        return (
            "--backend mavsdk needs --connect (MAVSDK owns its sockets and cannot run on the "
            "built-in mock's virtual clock): start `mavdq sim --autopilot px4` and pass "
            "--connect udpin:127.0.0.1:14540"
        )
    if input_level != "rate":
        return (
            f"{config_path}: input: torque flies only on the built-in mock's in-process "
            "torque input; use a rate-level config with --backend mavsdk"
        )
    for option, asked in (("--resume", resume), ("--signing-key", signing)):
        if asked:
            return f"{option} needs --backend pymavlink: {REFUSED_OPTIONS[option]}"
    return ""


@contextlib.contextmanager
def mavsdk_log(events: FlightEvents) -> Iterator[None]:
    """MAVSDK's own log (info and up: autopilot notices, warnings) as status lines, on
    the loop; its debug chatter is dropped instead of going to stdout."""
    loop = asyncio.get_running_loop()

    def on_log(level: LogLevel, message: str, _file: str | None, _line: int) -> bool:
        if level >= LogLevel.INFO:
            with contextlib.suppress(RuntimeError):  # the loop is closing
                loop.call_soon_threadsafe(events.status, f"mavsdk {level.name.lower()}: {message}")
        return True  # suppress MAVSDK's default printing

    log_subscribe(on_log)
    try:
        yield
    finally:
        log_unsubscribe()


class MavsdkBackend:
    """A flight over one :class:`MavsdkVehicle`, opened by :meth:`connect`."""

    tilt_compensation_by_controller = Px4Profile.tilt_compensation_by_controller
    positions_timed_by_autopilot = False
    """MAVSDK drops LOCAL_POSITION_NED's time_boot_ms: a local stamp is all there is, and
    under load MAVSDK hands queued positions over in bursts 1 ms apart. The estimate
    guard's observer read those as fast climbs (a hover held 0.26 m low with both cores
    busy), so this backend flies on positions as reported."""

    def __init__(
        self,
        url: str,
        config: ControllerConfig,
        *,
        baud: int | None = None,
        sysid: int | None = None,
        source: tuple[int, int] | None = None,
    ) -> None:
        self.url = url
        self.config = config
        self.baud = baud
        self.sysid = sysid
        self.source = source
        """mavdq's own (system, component) on the link; None: the config's"""
        self.name = f"{url} (MAVSDK {mavsdk.__version__}, native)"
        self._vehicle: MavsdkVehicle | None = None
        self.latency_ns: list[int] = []
        """per attitude-driven tick: MAVSDK's callback → ``set_attitude_rate`` returned"""
        self.handoff_ns: list[int] = []
        """per ATTITUDE: MAVSDK's callback thread → the handler on the event loop"""
        self._attitude_ns: int | None = None

    @property
    def vehicle(self) -> MavsdkVehicle:
        assert self._vehicle is not None, "connect() first"
        return self._vehicle

    def close(self) -> None:
        if self._vehicle is not None:
            self._vehicle.close()
            self._vehicle = None

    # --- before flying ------------------------------------------------------------------

    async def connect(self) -> Target:
        vehicle = await MavsdkVehicle.connect(
            self.url, self.config.link, baud=self.baud, sysid=self.sysid, source=self.source
        )
        self._vehicle = vehicle
        vehicle.require_px4()
        return Target(vehicle.system_id, None, Px4Profile.name, Px4Profile.offboard_mode_name)

    async def param_problems(self, resume: bool = False) -> list[ParamProblem]:
        """COM_OF_LOSS_T within ``link.px4`` bounds: the rule the PX4 profile applies
        (``--resume`` is refused on this backend before it connects)."""
        value = await self.vehicle.get_param_float(COM_OF_LOSS_T)
        problem = offboard_loss_problem(value, self.config.link)
        return [] if problem is None else [problem]

    async def fix_params(self, problems: list[ParamProblem]) -> None:
        for problem in problems:
            await self.vehicle.set_param_float(problem.name, float(problem.fix_value))

    async def request_streams(self, rate_hz: float) -> None:
        await self.vehicle.set_rates(rate_hz, rate_hz)

    def setpoint_sink(self) -> SetpointSink:
        vehicle = self.vehicle

        def send(setpoint: Setpoint) -> None:
            assert isinstance(setpoint, RateSetpoint)  # backend_refusal refused torque configs
            vehicle.send_attitude_rate(attitude_rate(setpoint))
            if self._attitude_ns is not None:  # a tick the attitude callback started
                self.latency_ns.append(time.perf_counter_ns() - self._attitude_ns)

        return send

    def attach(self, loop: ControlLoop, events: FlightEvents) -> list[Unsubscribe]:
        def on_attitude(sample: AttitudeSample) -> None:
            """Phase lock: the tick runs inside this call when the sample completes the state."""
            self.handoff_ns.append(time.perf_counter_ns() - sample.callback_ns)
            self._attitude_ns = sample.callback_ns
            try:
                loop.on_attitude(sample, sample.arrival)
            finally:
                self._attitude_ns = None

        def on_position(sample: PositionSample) -> None:
            loop.on_local_position(sample, sample.arrival)

        def watch_mode(mode: FlightMode) -> None:
            if mode != FlightMode.OFFBOARD:
                events.taken_over(mode.name)

        vehicle = self.vehicle
        vehicle.on_attitude(on_attitude)
        vehicle.on_position(on_position)
        vehicle.flight_mode.listen(watch_mode)
        return []  # MAVSDK's subscriptions end with the vehicle (close())

    def estimate_missing(self, state: StateAssembler) -> str:
        """MAVSDK's health flags stand in for ESTIMATOR_STATUS and the pre-arm bit:
        it derives them from SYS_STATUS (telemetry_impl.cpp ``process_sys_status``) and
        hides the messages themselves."""
        if state.position is None:
            return "no LOCAL_POSITION_NED yet"
        if state.attitude is None:
            return "no ATTITUDE yet"
        health = self.vehicle.health()
        if not health.is_local_position_ok:
            return "MAVSDK health: local position not ok"
        if not health.is_armable:
            # MAVSDK reads it from SYS_STATUS's pre-arm bit, as the pymavlink backend does
            return PREARM_FAILING
        return ""

    async def preflight(self, events: FlightEvents) -> None:
        """mavdq's preflight checks read raw MAVLink, which MAVSDK does not expose: its
        health flags (:meth:`estimate_missing`) are the gate here."""
        events.status(
            "preflight: MAVSDK's health flags gate the flight "
            "(mavdq's own checks: fly with the default --backend pymavlink, or mavdq preflight)"
        )

    # --- flying -------------------------------------------------------------------------

    async def enter_offboard(self, loop: ControlLoop) -> None:
        limit = self.config.link.setpoint_stream_timeout_s
        try:
            await asyncio.wait_for(loop.streaming.wait(), limit)
        except TimeoutError:
            raise LinkError(
                f"mavsdk: setpoints were not streaming within {limit:g} s; "
                "PX4 arms in OFFBOARD only with them"
            ) from None
        await self.vehicle.start_offboard(retry_after_s=loop.period)
        await self._expect(
            self.vehicle.flight_mode, lambda mode: mode == FlightMode.OFFBOARD, "OFFBOARD"
        )

    async def arm(self) -> None:
        await self.vehicle.arm()
        await self._expect(self.vehicle.armed, bool, "armed")

    async def disarm(self) -> None:
        await self.vehicle.disarm()
        await self._expect(self.vehicle.armed, lambda armed: not armed, "disarmed")

    def watch_link(self, watching: bool) -> None:
        """MAVSDK watches its link itself (REFUSED_OPTIONS)."""

    async def land(self) -> None:
        await self.vehicle.land()
        await self._expect(self.vehicle.flight_mode, lambda m: m == FlightMode.LAND, "LAND")

    async def disarmed_within(self, seconds: float) -> bool:
        return bool(await self.vehicle.armed.wait_for(lambda armed: not armed, seconds))

    async def resume_after_link_loss(
        self, loop: ControlLoop, origin_down: float, cancel: asyncio.Event, events: FlightEvents
    ) -> bool:
        return False  # refused before the flight (REFUSED_OPTIONS)

    def link_silent(self, stale_for: float) -> bool:
        return False

    async def _expect(self, watched: Watched[T], reached: Callable[[T], bool], what: str) -> None:
        limit = self.config.link.mode_change_timeout_s
        if not await watched.wait_for(reached, limit):
            mode = self.vehicle.flight_mode.value
            armed = "armed" if self.vehicle.armed.value else "disarmed"
            raise LinkError(
                f"mavsdk: {what} accepted but not shown within {limit:g} s "
                f"(mode {mode.name if mode is not None else 'unknown'}, {armed})"
            )

    # --- the outcome --------------------------------------------------------------------

    def autopilot_label(self) -> str:
        return Px4Profile.name

    def loop_stats(self, loop: ControlLoop) -> LoopStats:
        # latency_ms_*: from MAVSDK's attitude callback, the earliest mavdq sees a sample
        return dataclasses.replace(
            loop.stats,
            latency_ns=self.latency_ns,
            latency_span="ATTITUDE in MAVSDK's attitude callback (on its thread, after its "
            "own socket read and parse) -> set_attitude_rate returned",
        )

    def report_extra(self, loop: ControlLoop) -> dict[str, Any]:
        return {
            "backend": "mavsdk",
            "mavsdk": {
                "version": mavsdk.__version__,
                "api": "native (mavsdk>=4 plugin callbacks)",
                "connection": self.vehicle.name,
                "send_errors": self.vehicle.send_errors,
                "handoff_ms_p50": percentile_ms(self.handoff_ns, 50),
                "handoff_ms_p99": percentile_ms(self.handoff_ns, 99),
                "loop_latency_ms_p50": percentile_ms(loop.stats.latency_ns, 50),
                "loop_latency_ms_p99": percentile_ms(loop.stats.latency_ns, 99),
            },
        }
