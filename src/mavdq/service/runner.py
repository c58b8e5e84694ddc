"""Start a flight on the chosen link and backend, handle signals, write the report.

``--connect URL`` flies over a real link on the wall clock; without it the
built-in mock flies in-process on its virtual clock (``--realtime`` paces it to
the wall clock). ``--backend mavsdk`` carries the same flight through MAVSDK.
Whichever it is, :class:`~mavdq.service.flight.Flight` runs the one sequence and
:func:`_run` decides what a signal does. On the built-in mock, and only there, the flight
is also handed the plant's true state (``FlightPlan.truth``, :mod:`mavdq.service.truth`).
"""

from __future__ import annotations

import asyncio
import contextlib
import dataclasses
import json
import signal
import threading
import time
from collections.abc import AsyncIterator, Callable, Coroutine, Iterator
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any, Literal

from mavdq.control.types import Setpoint, TorqueSetpoint
from mavdq.errors import UserError
from mavdq.link import LinkError, MavlinkCodec, MavlinkEndpoint, SigningKey, TlogWriter, connect
from mavdq.link.transport import Transport
from mavdq.service.backends.mavlink import MavlinkBackend, torque_over_mavlink
from mavdq.service.flight import Flight, FlightOutcome, FlightPlan, FlightUi
from mavdq.service.report import json_ready
from mavdq.service.truth import TrueState

if TYPE_CHECKING:
    from mavdq.link.settings import LinkSettings
    from mavdq.sim.autopilot.base import MockAutopilot
    from mavdq.sim.autopilot.config import Flavour

Backend = Literal["pymavlink", "mavsdk"]


@dataclass
class LinkChoice:
    """Where to fly: a connection string, or the built-in mock (``url`` None)."""

    url: str | None
    baud: int | None = None
    sysid: int | None = None
    mock_autopilot: Flavour = "px4"
    mock_scenario: str = "default"
    mock_seed: int = 0
    realtime: bool = False
    signing: SigningKey | None = None
    """--signing-key: sign what mavdq sends, reject what is not signed with this key
    (the built-in mock gets the same key)"""
    mock_link: Callable[[Transport], Transport] | None = None
    """wraps the built-in mock's in-process link (faults injected by tests)"""
    backend: Backend = "pymavlink"
    """what carries the MAVLink: mavdq's own link, or MAVSDK (PX4 only, needs ``url``)"""
    mock_builder: Callable[[], MockAutopilot[Any]] | None = None
    """builds the built-in mock instead of ``build_autopilot(mock_autopilot, mock_scenario,
    mock_seed)``: a campaign's worker reuses the configs it has read, a test flies a plant
    variant (no signing with it)"""
    source_system: int | None = None
    """--source-system: mavdq's own system id instead of the config's ``link.system_id``"""
    source_component: int | None = None
    """--source-component: likewise for ``link.component_id``"""

    def source_ids(self, settings: LinkSettings) -> tuple[int, int]:
        """mavdq's own (system, component) on this link."""
        return settings.source_ids(self.source_system, self.source_component)


def _codec(plan: FlightPlan, link: LinkChoice) -> MavlinkCodec:
    """mavdq's end of the link: its own system and component id, signing if asked."""
    system, component = link.source_ids(plan.config.link)
    return MavlinkCodec(system, component, signing=link.signing)


def write_report(outcome: FlightOutcome, extra_path: Path | None) -> None:
    text = json.dumps(json_ready(outcome.report), indent=2, allow_nan=False)
    (outcome.log_dir / "report.json").write_text(text + "\n", encoding="utf-8")
    if extra_path is not None:
        extra_path.parent.mkdir(parents=True, exist_ok=True)
        extra_path.write_text(text + "\n", encoding="utf-8")


def check_link(plan: FlightPlan, link: LinkChoice) -> None:
    """Refuse, before anything opens, what the chosen backend cannot fly (one line)."""
    if link.backend != "mavsdk":
        if link.url is not None and plan.config.input == "torque":
            raise UserError(torque_over_mavlink(plan.config_path))
        return
    from mavdq.service.backends.mavsdk import backend_refusal

    autopilot = plan.forced_autopilot or (link.mock_autopilot if link.url is None else None)
    refusal = backend_refusal(
        autopilot=autopilot,
        builtin_mock=link.url is None,
        input_level=plan.config.input,
        config_path=plan.config_path,
        resume=plan.resume,
        signing=link.signing is not None,
    )
    if refusal:
        raise UserError(refusal)


def fly(plan: FlightPlan, link: LinkChoice, ui: FlightUi) -> FlightOutcome:
    """Fly ``plan`` over ``link``; blocks until the flight has ended.

    KeyboardInterrupt when a signal came before arming (nothing was flown).
    """
    check_link(plan, link)
    with held_signals():
        if link.backend == "mavsdk":
            return _interrupted_is_keyboard(lambda: asyncio.run(_fly_mavsdk(plan, link, ui)))
        if link.url is not None:
            return _interrupted_is_keyboard(lambda: asyncio.run(_fly_real(plan, link, ui)))
        return _fly_builtin(plan, link, ui)


def _interrupted_is_keyboard(run: Callable[[], FlightOutcome]) -> FlightOutcome:
    try:
        return run()
    except asyncio.CancelledError:  # Ctrl-C / SIGTERM before arming: _run cancelled it
        raise KeyboardInterrupt from None


async def _run(flight: Flight) -> FlightOutcome:
    """The flight, with Ctrl-C / SIGTERM / SIGHUP handled: once armed, hold then land (a
    signal during the landing changes nothing, and the report is written); before that,
    stop right away (disarming if the arm command went out)."""
    with _signals(flight):
        return await flight.run()


FLIGHT_SIGNALS: tuple[signal.Signals, ...] = (
    signal.SIGINT,
    signal.SIGTERM,
    *((signal.SIGHUP,) if hasattr(signal, "SIGHUP") else ()),
)
"""what stops a flight the controlled way (:func:`_signals`)"""


@contextlib.contextmanager
def _signals(flight: Flight) -> Iterator[None]:
    loop = asyncio.get_running_loop()
    task = asyncio.current_task()

    def interrupt(name: str) -> None:
        # Decided on the loop, not in the handler: the handler can run in the middle of the
        # task step that saw the vehicle armed, before ``flown`` is set, and a cancel it
        # scheduled would then cut an armed flight (no landing hold, no report). None
        # cancels once the flight's end began: a second Ctrl-C would cut the disarm the
        # first one started. Every signal before that cancels again: where an await
        # swallowed a cancellation (Python 3.11's wait_for does when its inner future
        # finishes at the same moment), the next Ctrl-C still stops the flight.
        # The abort stands either way: the flight checks it before each stage that
        # commands the vehicle, and while it waits for the estimate.
        flight.abort(name)
        if not flight.flown and not flight.finishing and task is not None:
            task.cancel()

    def on_signal(signum: int, _frame: object) -> None:
        loop.call_soon_threadsafe(interrupt, signal.Signals(signum).name)

    # signal.signal, not loop.add_signal_handler: the lockstep loop never waits on the
    # self-pipe that add_signal_handler relies on; call_soon_threadsafe works on both.
    # SIGHUP: the terminal or the SSH session went away, which must not cut a flight.
    # A signal the process ignores stays ignored, as Python leaves an ignored SIGINT:
    # under ``nohup`` a closed terminal does not end the mission, nor does a SIGINT the
    # shell keeps from a background job.
    previous: dict[signal.Signals, Any] = {}
    for sig in FLIGHT_SIGNALS:
        with contextlib.suppress(ValueError):  # not the main thread (tests)
            if signal.getsignal(sig) is not signal.SIG_IGN:
                previous[sig] = signal.signal(sig, on_signal)

    def late(signum: int, _frame: object) -> None:
        hold = _HOLD
        if hold is not None and flight.flown and hold.held is None:
            hold.held = signum  # the link and the logs close, the report is still to come
            return
        # nothing flown to keep, or a second one (a close that hangs): the process's own
        # handler takes it now, in place of the one held
        if hold is not None:
            hold.held = None
            hold.restore()
        else:
            for sig, handler in previous.items():
                signal.signal(sig, signal.SIG_DFL if handler is None else handler)
        signal.raise_signal(signum)

    try:
        yield
    finally:
        for sig in previous:
            signal.signal(sig, late)


class _Hold:
    """The process's own signal handlers while :func:`held_signals` lasts, and the one
    signal it holds for its end."""

    def __init__(self) -> None:
        self.handlers = {sig: signal.getsignal(sig) for sig in FLIGHT_SIGNALS}
        self.held: int | None = None

    def restore(self) -> None:
        for sig, handler in self.handlers.items():
            signal.signal(sig, signal.SIG_DFL if handler is None else handler)


_HOLD: _Hold | None = None
"""the outermost :func:`held_signals` of the main thread"""


@contextlib.contextmanager
def held_signals() -> Iterator[None]:
    """Around a flight and what follows it (``fly`` itself, and the command's report and
    summary around that): a signal after a flight that flew is held until the block ends,
    then raised to the process's own handler, so the report is written first; a second
    one is raised at once, so a close that hangs can still be stopped. The process's
    handlers are back when the block ends. The outermost block holds; inner ones and
    other threads (a campaign's workers, which take no signals) change nothing."""
    global _HOLD
    if _HOLD is not None or threading.current_thread() is not threading.main_thread():
        yield
        return
    hold = _HOLD = _Hold()
    failed = False
    try:
        yield
    except BaseException:
        failed = True  # its own error is what the caller sees
        raise
    finally:
        _HOLD = None
        hold.restore()
        if hold.held is not None and not failed:
            signal.raise_signal(hold.held)


# --- mavdq's own link -------------------------------------------------------------------


async def _fly_mavlink(
    plan: FlightPlan,
    open_endpoint: Callable[[TlogWriter | None], Coroutine[Any, Any, MavlinkEndpoint]],
    ui: FlightUi,
    torque_sink: Callable[[Setpoint], None] | None = None,
) -> FlightOutcome:
    async with _tlog(plan) as tlog:
        endpoint = await open_endpoint(tlog)
        try:
            backend = MavlinkBackend(
                endpoint,
                plan.config,
                config_path=plan.config_path,
                builtin_mock=plan.builtin_mock,
                forced_autopilot=plan.forced_autopilot,
                connection=plan.connection,
                torque_sink=torque_sink,
            )
            try:
                flight = Flight(plan, backend, ui)
                if tlog is not None:
                    tlog.on_write_error = flight.log_write_failed
                return await _run(flight)
            except LinkError as exc:
                hint = endpoint.signing_hint() or endpoint.unanswered_hint()
                if hint and hint not in str(exc):
                    raise LinkError(f"{exc}; {hint}") from None
                raise
        finally:
            await endpoint.close()


@contextlib.asynccontextmanager
async def _tlog(plan: FlightPlan) -> AsyncIterator[TlogWriter | None]:
    """The flight's tlog in its log folder, or none at all when ``plan.logs`` is off."""
    if not plan.logs:
        yield None
        return
    try:
        plan.log_dir.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise UserError(
            f"{plan.log_dir}: cannot make the flight's log folder: {exc.strerror}"
        ) from None
    async with TlogWriter(
        plan.log_dir / "flight.tlog", plan.config.link.tlog_flush_period_s
    ) as tlog:
        yield tlog


async def _fly_real(plan: FlightPlan, link: LinkChoice, ui: FlightUi) -> FlightOutcome:
    url = link.url
    assert url is not None

    async def open_real(tlog: TlogWriter | None) -> MavlinkEndpoint:
        return await connect(
            url,
            plan.config.link,
            baud=link.baud,
            sysid=link.sysid,
            tlog=tlog,
            codec=_codec(plan, link),
        )

    return await _fly_mavlink(plan, open_real, ui)


def _fly_builtin(plan: FlightPlan, link: LinkChoice, ui: FlightUi) -> FlightOutcome:
    # Imported here: only the built-in mock needs the simulator.
    from mavdq.link.signing import signing_timestamp
    from mavdq.service.lockstep import LockstepTransport, VirtualTimeEventLoop
    from mavdq.sim.autopilot import SigningSetup, build_autopilot
    from mavdq.sim.lockstep import LockstepMock

    wall0 = time.time()
    signing = None
    if link.signing is not None:
        signing = SigningSetup(
            link.signing.secret,
            initial_timestamp=signing_timestamp(wall0),
            wall_clock=lambda: wall0 + autopilot.now,
        )
    if link.mock_builder is not None:
        if signing is not None:
            raise ValueError("LinkChoice.mock_builder: signing needs build_autopilot's mock")
        autopilot = link.mock_builder()
    else:
        autopilot = build_autopilot(
            link.mock_autopilot, scenario=link.mock_scenario, seed=link.mock_seed, signing=signing
        )

    def truth() -> TrueState:
        # The plant's own state, read only (no noise drawn, nothing stepped).
        true = autopilot.plant.true_state()
        return TrueState(true.position_ned, true.euler[2])

    plan = dataclasses.replace(plan, truth=truth)
    transport = LockstepTransport(LockstepMock(autopilot))
    loop = VirtualTimeEventLoop(transport, pace=link.realtime)
    wall0 -= transport.mock.now
    wrap = link.mock_link or (lambda inner: inner)

    def torque_sink(setpoint: Setpoint) -> None:
        assert isinstance(setpoint, TorqueSetpoint)
        autopilot.set_torque_input(setpoint.torque_frd, setpoint.thrust_n)

    async def open_mock(tlog: TlogWriter | None) -> MavlinkEndpoint:
        endpoint = MavlinkEndpoint(
            wrap(transport),
            plan.config.link,
            name=f"built-in mock ({link.mock_autopilot})",
            codec=_codec(plan, link),
            tlog=tlog,
            clock=loop.time,
            wall_clock=lambda: wall0 + loop.time(),
        )
        endpoint.start()
        return endpoint

    try:
        asyncio.set_event_loop(loop)
        return _interrupted_is_keyboard(
            lambda: loop.run_until_complete(_fly_mavlink(plan, open_mock, ui, torque_sink))
        )
    finally:
        with contextlib.suppress(Exception):
            loop.run_until_complete(loop.shutdown_asyncgens())
        asyncio.set_event_loop(None)
        loop.close()


# --- MAVSDK -----------------------------------------------------------------------------


async def _fly_mavsdk(plan: FlightPlan, link: LinkChoice, ui: FlightUi) -> FlightOutcome:
    from mavdq.service.backends.mavsdk import MavsdkBackend, mavsdk_log

    assert link.url is not None
    plan.log_dir.mkdir(parents=True, exist_ok=True)
    backend = MavsdkBackend(
        link.url,
        plan.config,
        baud=link.baud,
        sysid=link.sysid,
        source=link.source_ids(plan.config.link),
    )
    flight = Flight(plan, backend, ui)
    with mavsdk_log(flight):
        try:
            return await _run(flight)
        finally:
            backend.close()
