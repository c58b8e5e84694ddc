"""One PX4 seen through MAVSDK's native binding (``mavsdk`` ≥ 4), bridged to asyncio.

mavdq uses the binding's plugin classes (``mavsdk.plugins.telemetry/offboard/action/param``)
with their callback APIs, and hands every callback to the event loop itself with
``call_soon_threadsafe``. It does not go through ``mavsdk.asyncio``: that wrapper runs
each call in a thread-pool executor and each subscription through a queue and an async
generator, a thread hop per setpoint on the hot path. ``set_attitude_rate`` itself never
blocks (MAVSDK offboard_impl.cpp stores the setpoint and queues the message at once), so
it is called directly from the tick.

MAVSDK owns the socket: there is no mavdq endpoint, no ``.tlog`` and no link counters.
"""

from __future__ import annotations

import asyncio
import contextlib
import time
from collections.abc import Callable
from typing import Any, Generic, TypeVar

from mavsdk import Autopilot, Configuration, ConnectionResult, Mavsdk, System
from mavsdk.plugins.action import Action, ActionResult
from mavsdk.plugins.offboard import AttitudeRate, Offboard, OffboardError, OffboardResult
from mavsdk.plugins.param import Param, ParamError
from mavsdk.plugins.telemetry import FlightMode, Health, Telemetry, TelemetryResult

from mavdq.errors import UserError
from mavdq.link.connection import SerialSpec, TcpSpec, UdpSpec, parse_connection
from mavdq.link.errors import LinkError
from mavdq.link.mavsdk.messages import (
    AttitudeSample,
    PositionSample,
    attitude_sample,
    position_sample,
)
from mavdq.link.settings import LinkSettings

T = TypeVar("T")
SYSTEM_RECHECK_S = 0.5
"""with ``--sysid``: look at the known systems again this often (a system can show up
before MAVSDK has heard its autopilot component)"""


def mavsdk_url(url: str, baud: int | None = None) -> str:
    """A pymavlink connection string (DESIGN §6) as a MAVSDK connection URL.

    ``udpin:H:P`` → ``udpin://H:P``, ``udpout:H:P`` → ``udpout://H:P``, ``tcp:H:P`` (a
    client, as in pymavlink) → ``tcpout://H:P``, a serial device → ``serial://DEV:BAUD``.
    """
    spec = parse_connection(url, baud)
    if isinstance(spec, UdpSpec):
        return f"{spec.mode}://{_host(spec.host)}:{spec.port}"
    if isinstance(spec, TcpSpec):
        return f"tcpout://{_host(spec.host)}:{spec.port}"
    assert isinstance(spec, SerialSpec)
    return f"serial://{spec.device}:{spec.baud}"


def _host(host: str) -> str:
    return f"[{host}]" if ":" in host else host


def _settle(future: asyncio.Future[Any], value: object) -> None:
    if not future.done():
        future.set_result(value)


class Watched(Generic[T]):
    """The newest value of a telemetry item, and a way to wait until it satisfies a test."""

    def __init__(self) -> None:
        self.value: T | None = None
        self._listeners: list[Callable[[T], None]] = []
        self._waiters: list[tuple[Callable[[T], bool], asyncio.Future[bool]]] = []

    def listen(self, listener: Callable[[T], None]) -> None:
        """``listener(value)`` on every update."""
        self._listeners.append(listener)

    def set(self, value: T) -> None:
        self.value = value
        for listener in self._listeners:
            listener(value)
        for predicate, future in self._waiters:
            if not future.done() and predicate(value):
                future.set_result(True)

    async def wait_for(self, predicate: Callable[[T], bool], timeout_s: float) -> bool:
        """True once the value satisfies ``predicate``; False after ``timeout_s``."""
        if self.value is not None and predicate(self.value):
            return True
        entry = (predicate, asyncio.get_running_loop().create_future())
        self._waiters.append(entry)
        try:
            return bool(await asyncio.wait_for(entry[1], timeout_s))
        except TimeoutError:
            return False
        finally:
            self._waiters.remove(entry)


def mavsdk_configuration(
    settings: LinkSettings, source: tuple[int, int] | None = None
) -> Configuration:
    """MAVSDK speaking as ``source`` (system, component), by default the config's
    ``link.system_id``/``component_id``, and always sending its HEARTBEAT. MAVSDK picks the
    HEARTBEAT's type from the component id (``component_type_for_component_id``): a ground
    station's (MAV_TYPE_GCS) for 190, MAV_TYPE_GENERIC for 191, where mavdq's own link
    beats as MAV_TYPE_ONBOARD_CONTROLLER; neither counts as a ground station."""
    system_id, component_id = (
        source if source is not None else (settings.system_id, settings.component_id)
    )
    return Configuration.create_manual(system_id, component_id, True)


class MavsdkVehicle:
    """Telemetry in, setpoints and commands out; every callback runs on the event loop."""

    def __init__(self, sdk: Mavsdk, system: System, settings: LinkSettings, name: str) -> None:
        self.sdk = sdk
        self.system = system
        self.settings = settings
        self.name = name
        self.system_id = system.get_system_id()
        self.autopilot = system.autopilot_type()
        self.telemetry = Telemetry(system)
        self.offboard = Offboard(system)
        self.action = Action(system)
        self.param = Param(system)
        self.flight_mode: Watched[FlightMode] = Watched()
        self.armed: Watched[bool] = Watched()
        self.send_errors = 0
        self._loop = asyncio.get_running_loop()
        self._unsubscribe: list[Callable[[], None]] = []
        self._last_time_boot_ms = 0
        self._last_time_boot_arrival = 0.0
        """when the ATTITUDE carrying ``_last_time_boot_ms`` arrived (loop time)"""
        self._last_position_ms = 0
        """the stamp given to the last position sample"""
        self._watch(self.telemetry.subscribe_flight_mode, "flight_mode", self.flight_mode.set)
        self._watch(self.telemetry.subscribe_armed, "armed", self.armed.set)

    # --- connecting --------------------------------------------------------------

    @classmethod
    async def connect(
        cls,
        url: str,
        settings: LinkSettings,
        *,
        baud: int | None = None,
        sysid: int | None = None,
        source: tuple[int, int] | None = None,
    ) -> MavsdkVehicle:
        """Open ``url`` and wait for the autopilot (``sysid``, or the first one heard).

        MAVSDK speaks as ``source`` (system, component; default the config's
        ``link.system_id``/``component_id``), as mavdq's own link would, not as MAVSDK's
        own ground-station default, system 245."""
        target = mavsdk_url(url, baud)
        sdk = Mavsdk(mavsdk_configuration(settings, source))
        try:
            result = await asyncio.to_thread(sdk.add_any_connection, target)
            if result != ConnectionResult.SUCCESS:
                raise LinkError(f"mavsdk: cannot open {target} ({url}): {result.name}")
            system = await _find_autopilot(sdk, settings.target_timeout_s, sysid)
            if system is None:
                which = f"no system {sysid}" if sysid is not None else "no autopilot"
                raise LinkError(
                    f"mavsdk: {which} heard on {target} within {settings.target_timeout_s:g} s "
                    "(link.target_timeout_s); is the autopilot sending there?"
                )
            return cls(sdk, system, settings, target)
        except BaseException:
            sdk.destroy()
            raise

    def require_px4(self) -> None:
        if self.autopilot != Autopilot.PX4:
            raise UserError(
                f"--backend mavsdk flies PX4 only; system {self.system_id} on {self.name} "
                f"reports {self.autopilot.name}: use --backend pymavlink"
            )

    def close(self) -> None:
        for unsubscribe in reversed(self._unsubscribe):
            unsubscribe()
        self._unsubscribe.clear()
        self.sdk.destroy()

    # --- telemetry -------------------------------------------------------------------

    def _watch(
        self, subscribe: Callable[..., Any], name: str, handler: Callable[[Any], None]
    ) -> None:
        loop = self._loop

        def callback(value: T, _user_data: object) -> None:
            loop.call_soon_threadsafe(handler, value)

        handle = subscribe(callback)
        unsubscribe = getattr(self.telemetry, f"unsubscribe_{name}")
        self._unsubscribe.append(lambda: unsubscribe(handle))

    def on_attitude(self, handler: Callable[[AttitudeSample], None]) -> None:
        """``handler(sample)`` on the loop for each ATTITUDE; timed in MAVSDK's callback."""
        loop, telemetry, system_id = self._loop, self.telemetry, self.system_id

        def callback(euler: Any, _user_data: object) -> None:
            callback_ns = time.perf_counter_ns()
            arrival = loop.time()
            rates = telemetry.attitude_angular_velocity_body()
            sample = attitude_sample(
                euler, rates, system_id=system_id, arrival=arrival, callback_ns=callback_ns
            )
            if sample.time_boot_ms > self._last_time_boot_ms:
                self._last_time_boot_ms = sample.time_boot_ms
                self._last_time_boot_arrival = arrival
            loop.call_soon_threadsafe(handler, sample)

        handle = telemetry.subscribe_attitude_euler(callback)
        self._unsubscribe.append(lambda: telemetry.unsubscribe_attitude_euler(handle))

    def on_position(self, handler: Callable[[PositionSample], None]) -> None:
        loop, telemetry, system_id = self._loop, self.telemetry, self.system_id

        def callback(pv: Any, _user_data: object) -> None:
            arrival = loop.time()
            # MAVSDK's position carries no time_boot_ms: the newest ATTITUDE's, plus the
            # time since it arrived (never backwards), so that an ATTITUDE stall does not
            # stamp positions 0 and then 170 ms apart (the estimate guard reads Δt).
            elapsed_ms = int(1000.0 * (arrival - self._last_time_boot_arrival))
            stamp = max(self._last_position_ms + 1, self._last_time_boot_ms + elapsed_ms)
            self._last_position_ms = stamp
            sample = position_sample(
                pv,
                system_id=system_id,
                time_boot_ms=stamp,
                arrival=arrival,
            )
            loop.call_soon_threadsafe(handler, sample)

        handle = telemetry.subscribe_position_velocity_ned(callback)
        self._unsubscribe.append(lambda: telemetry.unsubscribe_position_velocity_ned(handle))

    def health(self) -> Health:
        """MAVSDK's newest health flags (from SYS_STATUS, HOME_POSITION)."""
        return self.telemetry.health()

    async def set_rates(self, attitude_hz: float, position_hz: float) -> None:
        """ATTITUDE and LOCAL_POSITION_NED at these rates (MAV_CMD_SET_MESSAGE_INTERVAL)."""
        for what, start in (
            ("ATTITUDE", lambda cb: self.telemetry.set_rate_attitude_euler_async(attitude_hz, cb)),
            (
                "LOCAL_POSITION_NED",
                lambda cb: self.telemetry.set_rate_position_velocity_ned_async(position_hz, cb),
            ),
        ):
            result = await self._result(start)
            if result != TelemetryResult.SUCCESS:
                raise LinkError(f"mavsdk: setting the {what} rate failed: {result.name}")

    # --- setpoints and commands --------------------------------------------------------

    def send_attitude_rate(self, rate: AttitudeRate) -> bool:
        """The hot path: stores and sends at once, never blocks. False if MAVSDK refused."""
        try:
            self.offboard.set_attitude_rate(rate)
        except OffboardError:
            self.send_errors += 1
            return False
        return True

    async def start_offboard(self, retry_after_s: float) -> None:
        """MAV_CMD_DO_SET_MODE to OFFBOARD (MAVSDK offboard_impl.cpp ``start``).

        Before ``start`` MAVSDK drops its setpoint on every HEARTBEAT that does not show
        OFFBOARD (``process_heartbeat``), so ``start`` can find none and answer
        NO_SETPOINT_SET; the next tick sets one again, so that answer is retried after
        ``retry_after_s`` until ``mode_change_timeout_s``.
        """
        deadline = self._loop.time() + self.settings.mode_change_timeout_s
        while True:
            result = await self._result(self.offboard.start_async)
            if result == OffboardResult.SUCCESS:
                return
            if result != OffboardResult.NO_SETPOINT_SET or self._loop.time() > deadline:
                raise LinkError(f"mavsdk: offboard start failed: {result.name}")
            await asyncio.sleep(retry_after_s)

    async def arm(self) -> None:
        result = await self._result(self.action.arm_async)
        if result != ActionResult.SUCCESS:
            raise LinkError(f"mavsdk: arming failed: {result.name}")

    async def disarm(self) -> None:
        result = await self._result(self.action.disarm_async)
        if result != ActionResult.SUCCESS:
            raise LinkError(f"mavsdk: disarming failed: {result.name}")

    async def land(self) -> None:
        """MAV_CMD_NAV_LAND: PX4 switches to AUTO.LAND."""
        result = await self._result(self.action.land_async)
        if result != ActionResult.SUCCESS:
            raise LinkError(f"mavsdk: land failed: {result.name}")

    async def get_param_float(self, name: str) -> float:
        try:
            return float(await asyncio.to_thread(self.param.get_param_float, name))
        except ParamError as exc:
            raise LinkError(f"mavsdk: reading {name} failed: {exc.result.name}") from None

    async def set_param_float(self, name: str, value: float) -> None:
        try:
            await asyncio.to_thread(self.param.set_param_float, name, value)
        except ParamError as exc:
            raise LinkError(f"mavsdk: setting {name}={value:g} failed: {exc.result.name}") from None

    async def _result(self, start: Callable[[Callable[[Any, object], None]], None]) -> Any:
        """Run a MAVSDK ``*_async(callback)`` call and await the result it calls back with.

        MAVSDK times out and retries commands itself; ``command.in_progress_timeout_s`` is
        only a guard against a callback that never comes.
        """
        loop = self._loop
        future: asyncio.Future[Any] = loop.create_future()

        def done(result: Any, _user_data: object) -> None:
            loop.call_soon_threadsafe(_settle, future, result)

        start(done)
        return await asyncio.wait_for(future, self.settings.command.in_progress_timeout_s)


async def _find_autopilot(sdk: Mavsdk, timeout_s: float, sysid: int | None) -> System | None:
    loop = asyncio.get_running_loop()
    if sysid is None:
        found: asyncio.Future[System | None] = loop.create_future()
        handle = sdk.first_autopilot_async(
            timeout_s, lambda system: loop.call_soon_threadsafe(_settle, found, system)
        )
        try:
            return await found
        finally:
            sdk.cancel_first_autopilot(handle)

    arrived = asyncio.Event()
    handle = sdk.subscribe_on_new_system(lambda _ud: loop.call_soon_threadsafe(arrived.set))
    deadline = loop.time() + timeout_s
    try:
        while True:
            for system in sdk.get_systems():
                if system.get_system_id() == sysid and system.has_autopilot():
                    return system
            remaining = deadline - loop.time()
            if remaining <= 0:
                return None
            arrived.clear()
            with contextlib.suppress(TimeoutError):
                # A new system, or a second look once its autopilot component is known.
                await asyncio.wait_for(arrived.wait(), min(remaining, SYSTEM_RECHECK_S))
    finally:
        sdk.unsubscribe_on_new_system(handle)
