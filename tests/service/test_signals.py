"""What Ctrl-C / SIGTERM / SIGHUP does at each stage of the one flight sequence
(service/runner.py), whichever backend carries it: before arming it stops at once (and
disarms if the arm command went out), once armed it holds then lands, during the landing
it changes nothing and the report is still written.

The signal is real (``os.kill`` of this process, taken by the handler ``fly`` installs),
sent from the flight's own status line at the stage named; the flight is the built-in
mock in lockstep.
"""

from __future__ import annotations

import asyncio
import dataclasses
import json
import os
import signal
from pathlib import Path
from typing import Any

import pytest

from mavdq.config import load_controller_config
from mavdq.mission import load_mission
from mavdq.mission.loader import mission_config_path
from mavdq.mission.schema import HOLD_PHASE
from mavdq.service.flight import Flight, FlightPlan
from mavdq.service.runner import LinkChoice, _signals, fly, held_signals, write_report
from mavdq.sim.autopilot import build_autopilot

REPO = Path(__file__).resolve().parents[2]
HOVER = REPO / "missions" / "hover.yaml"


class SignalAt:
    """A UI that signals this process when the flight says ``stage``."""

    def __init__(self, stage: str, signum: int, after_s: float = 0.0) -> None:
        self.stage, self.signum, self.after_s = stage, signum, after_s
        self.lines: list[str] = []
        self.sent = False

    def status(self, text: str) -> None:
        self.lines.append(text)
        if not self.sent and text.startswith(self.stage):
            self.sent = True
            if self.after_s:  # on the flight's own (virtual) clock
                asyncio.get_running_loop().call_later(self.after_s, self._send)
            else:
                self._send()

    def _send(self) -> None:
        os.kill(os.getpid(), self.signum)

    def progress(self, *_args: object) -> None:
        pass


def _plan(tmp_path: Path) -> FlightPlan:
    mission = load_mission(HOVER)
    config_path = mission_config_path(HOVER, mission)
    return FlightPlan(
        mission=mission,
        mission_path=str(HOVER),
        config=load_controller_config(config_path),
        config_path=str(config_path),
        log_dir=tmp_path / "flight",
        arm_allowed=True,
        builtin_mock=True,
    )


@pytest.mark.parametrize("signum", [signal.SIGINT, signal.SIGTERM], ids=["SIGINT", "SIGTERM"])
def test_a_signal_before_arming_stops_at_once(tmp_path: Path, signum: int) -> None:
    ui = SignalAt("streaming setpoints", signum)
    with pytest.raises(KeyboardInterrupt):
        fly(_plan(tmp_path), LinkChoice(url=None), ui)
    assert ui.sent
    assert not any(line.startswith(("arming", "landing", "stopped while")) for line in ui.lines)


@pytest.mark.parametrize("flavour", ["px4", "ardupilot"])
def test_a_signal_while_arming_disarms_the_vehicle_before_stopping(
    tmp_path: Path, flavour: str
) -> None:
    """The arm command goes out before the armed HEARTBEAT comes back: stopped in between,
    the vehicle would be left armed on the ground with nobody commanding it."""
    mocks: list[Any] = []

    def build() -> Any:
        mocks.append(build_autopilot(flavour))  # type: ignore[arg-type]
        return mocks[-1]

    ui = SignalAt("arming", signal.SIGINT)
    plan = dataclasses.replace(_plan(tmp_path), set_params=True)  # ArduPilot's GUID_* too
    with pytest.raises(KeyboardInterrupt):
        fly(plan, LinkChoice(url=None, mock_autopilot=flavour, mock_builder=build), ui)
    assert ui.sent
    assert "stopped while arming: disarming" in ui.lines and "disarmed" in ui.lines, ui.lines
    mode = {"px4": "OFFBOARD", "ardupilot": "GUIDED"}[flavour]  # as each one's GCS names it
    assert f"streaming setpoints; entering {mode}" in ui.lines, ui.lines
    assert not mocks[0].armed
    assert not any(line.startswith("landing") for line in ui.lines)


def test_a_signal_whose_cancel_was_swallowed_while_arming_still_disarms(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    """Python 3.11's wait_for can swallow the cancel a signal sends while the arm command
    waits for its answer: the abort stands, the arming completes, and the flight must
    still stop unflown and disarm, not hold the armed vehicle on the ground at hover
    thrust and then land it."""
    import mavdq.service.runner as runner

    flights: list[Flight] = []

    class Seen(Flight):
        def __init__(self, *args: Any, **kwargs: Any) -> None:
            super().__init__(*args, **kwargs)
            flights.append(self)

    class AbortAtArming(SignalAt):
        def _send(self) -> None:
            flights[0].abort("SIGINT")  # the handler's abort, its cancel lost

    monkeypatch.setattr(runner, "Flight", Seen)
    mocks: list[Any] = []

    def build() -> Any:
        mocks.append(build_autopilot("px4"))
        return mocks[-1]

    ui = AbortAtArming("arming", signal.SIGINT)
    with pytest.raises(KeyboardInterrupt):
        fly(_plan(tmp_path), LinkChoice(url=None, mock_builder=build), ui)
    assert ui.sent
    assert "stopped while arming: disarming" in ui.lines and "disarmed" in ui.lines, ui.lines
    assert not any("holding" in line or "landing" in line for line in ui.lines), ui.lines
    assert not mocks[0].armed


@pytest.mark.parametrize(
    "signum", [signal.SIGINT, signal.SIGTERM, signal.SIGHUP], ids=["SIGINT", "SIGTERM", "SIGHUP"]
)
def test_a_signal_in_flight_holds_then_lands(tmp_path: Path, signum: int) -> None:
    ui = SignalAt("flying hover", signum)
    outcome = fly(_plan(tmp_path), LinkChoice(url=None), ui)
    name = signal.Signals(signum).name
    assert outcome.report["failsafes"] == [f"{name}: holding, then landing"]
    assert "landed and disarmed" in ui.lines
    rows = (outcome.log_dir / "flight.csv").read_text().splitlines()
    assert any(f",{HOLD_PHASE}," in row for row in rows)
    # Stopped in the take-off: no steady window flown. Said so, and report.json stays
    # JSON (no NaN token, which strict parsers refuse).
    assert (
        "x steady |error|: not measured, no steady window flown"
        in (outcome.report["criteria_missed"])
    )
    write_report(outcome, None)
    report = json.loads((outcome.log_dir / "report.json").read_text(), parse_constant=_refuse)
    assert report["axes"]["x"]["steady_max_abs"] is None


def _refuse(constant: str) -> None:
    raise AssertionError(f"{constant} is not JSON")


@pytest.mark.parametrize("signum", [signal.SIGHUP, signal.SIGINT], ids=["SIGHUP", "SIGINT"])
def test_a_signal_the_process_ignores_leaves_the_mission_flying(
    tmp_path: Path, signum: int
) -> None:
    """``nohup mavdq fly …`` ignores SIGHUP, and a shell's background job SIGINT: the
    terminal closing must not land a mission its pilot detached on purpose."""
    before = signal.signal(signum, signal.SIG_IGN)
    try:
        ui = SignalAt("flying hover", signum)
        outcome = fly(_plan(tmp_path), LinkChoice(url=None), ui)
        assert signal.getsignal(signum) is signal.SIG_IGN
    finally:
        signal.signal(signum, before)
    assert ui.sent
    assert outcome.report["failsafes"] == [], outcome.report["failsafes"]
    assert outcome.report["passed"], outcome.report


@pytest.mark.parametrize("flavour", ["px4", "ardupilot"])
def test_a_signal_ends_the_mission_and_the_hold_and_landing_after_it_are_not_judged(
    tmp_path: Path, flavour: str
) -> None:
    """Ctrl-C in the hover's steady window: the errors it was flown with are judged up
    to the signal, not the hold, nor the descent before the autopilot's HEARTBEAT shows
    LAND (ArduPilot's comes up to a second late; 0.455 m of false height error)."""
    ui = SignalAt("flying hover", signal.SIGINT, after_s=22.0)
    plan = dataclasses.replace(_plan(tmp_path), set_params=True)
    outcome = fly(plan, LinkChoice(url=None, mock_autopilot=flavour), ui)
    assert outcome.report["failsafes"] == ["SIGINT: holding, then landing"]
    assert outcome.report["criteria_missed"] == ["mission not completed"], outcome.report
    assert 21.9 < outcome.report["duration_s"] < 22.1  # flown to the signal, not beyond


def test_a_signal_during_the_landing_changes_nothing_and_the_flight_reports(
    tmp_path: Path,
) -> None:
    ui = SignalAt("landing", signal.SIGINT, after_s=1.0)  # descending under AUTO.LAND
    outcome = fly(_plan(tmp_path), LinkChoice(url=None), ui)
    assert ui.sent
    assert outcome.report["passed"], outcome.report
    assert outcome.report["failsafes"] == []
    assert "landed and disarmed" in ui.lines
    assert outcome.report["mission"] == "hover" and outcome.log_dir.is_dir()


class SignalAtEach(SignalAt):
    """A UI that signals this process at each of ``stages``, once each."""

    def __init__(self, stages: tuple[str, ...], signum: int) -> None:
        super().__init__(stages[0], signum)
        self.stages = list(stages)
        self.count = 0

    def status(self, text: str) -> None:
        self.lines.append(text)
        if self.stages and text.startswith(self.stages[0]):
            self.stages.pop(0)
            self.sent = True
            self.count += 1
            self._send()


def test_a_second_signal_does_not_cut_the_disarm_the_first_one_started(tmp_path: Path) -> None:
    """Ctrl-C while arming starts a disarm; a second Ctrl-C during that disarm used to
    cancel it too, which over a slow link leaves the vehicle armed on the ground."""
    mocks: list[Any] = []

    def build() -> Any:
        mocks.append(build_autopilot("px4"))
        return mocks[-1]

    ui = SignalAtEach(("arming", "stopped while arming: disarming"), signal.SIGINT)
    with pytest.raises(KeyboardInterrupt):
        fly(_plan(tmp_path), LinkChoice(url=None, mock_builder=build), ui)
    assert ui.count == 2
    assert "disarmed" in ui.lines, ui.lines  # the disarm's COMMAND_ACK was waited for
    assert not mocks[0].armed


def test_a_signal_taken_just_before_the_armed_state_was_seen_lands_not_cancels(
    tmp_path: Path,
) -> None:
    """The handler can run in the task step that saw the armed HEARTBEAT, before ``flown``
    is set: what the signal does is decided when the loop takes it, by then armed (a
    cancel would have cut the armed flight, and lost its report)."""
    flight = Flight(_plan(tmp_path), backend=None)  # type: ignore[arg-type]  # (never run)

    async def armed_as_the_signal_comes() -> None:
        with _signals(flight):
            signal.raise_signal(signal.SIGINT)  # the handler runs here, unarmed
            flight.flown = True  # the same step goes on to the armed state
            await asyncio.sleep(0)  # the loop takes the signal
            await asyncio.sleep(0)

    with held_signals():  # as fly() does
        asyncio.run(armed_as_the_signal_comes())  # a cancel would raise CancelledError here
    assert flight.aborting  # the controlled landing's abort stands


def test_every_signal_before_arming_cancels_even_after_a_cancel_was_swallowed(
    tmp_path: Path,
) -> None:
    """Python 3.11's wait_for can swallow a cancellation that lands as its inner future
    finishes; the next Ctrl-C must still stop the flight, not be taken for a repeat."""
    flight = Flight(_plan(tmp_path), backend=None)  # type: ignore[arg-type]  # (never run)

    async def swallowed_then_signalled_again() -> None:
        with _signals(flight):
            signal.raise_signal(signal.SIGINT)
            try:
                await asyncio.sleep(1.0)  # the first cancel lands here...
            except asyncio.CancelledError:
                task = asyncio.current_task()
                assert task is not None
                task.uncancel()  # ...and is swallowed
            signal.raise_signal(signal.SIGINT)
            await asyncio.sleep(1.0)  # the second one cancels again

    with held_signals(), pytest.raises(asyncio.CancelledError):
        asyncio.run(swallowed_then_signalled_again())


class Recorded:
    """The process's own handler for SIGINT while a test lasts (an xdist worker's need not
    raise KeyboardInterrupt): the signals it got."""

    def __init__(self) -> None:
        self.seen: list[int] = []

    def __call__(self, signum: int, _frame: object) -> None:
        self.seen.append(signum)

    def __enter__(self) -> Recorded:
        self._previous = signal.signal(signal.SIGINT, self)
        return self

    def __exit__(self, *_exc: object) -> None:
        signal.signal(signal.SIGINT, self._previous)


def _closing_after(flight: Flight, flown: bool, signals: int) -> None:
    """A flight that ended (flown or not), then ``signals`` Ctrl-Cs while it closes."""

    async def closing() -> None:
        with _signals(flight):
            flight.flown = flown
        for _ in range(signals):
            signal.raise_signal(signal.SIGINT)
        await asyncio.sleep(0)

    asyncio.run(closing())


def test_a_signal_after_a_flown_flight_waits_for_its_report_then_is_raised(
    tmp_path: Path,
) -> None:
    """While the link and the logs close and the report is written (``held_signals``, as
    ``mavdq fly`` wraps it), a Ctrl-C after a flight that flew is held: a KeyboardInterrupt
    there would lose the report. It reaches the process's own handler when the block ends,
    and that handler is back."""
    flight = Flight(_plan(tmp_path), backend=None)  # type: ignore[arg-type]  # (never run)
    with Recorded() as own:
        with held_signals():
            _closing_after(flight, flown=True, signals=1)
            assert own.seen == []  # held: the report is written here
        assert own.seen == [signal.SIGINT]
        assert signal.getsignal(signal.SIGINT) is own


@pytest.mark.parametrize(
    ("flown", "signals"), [(True, 2), (False, 1)], ids=["a-second-one", "nothing-flown"]
)
def test_a_late_signal_goes_through_at_once_when_nothing_is_left_to_keep(
    tmp_path: Path, flown: bool, signals: int
) -> None:
    """A second Ctrl-C while a flown flight closes (a close that hangs must stay
    stoppable), or any after a flight that never flew, reaches the process's own handler
    at once."""
    flight = Flight(_plan(tmp_path), backend=None)  # type: ignore[arg-type]  # (never run)
    with Recorded() as own:
        with held_signals():
            _closing_after(flight, flown=flown, signals=signals)
            assert own.seen == [signal.SIGINT]
        assert own.seen == [signal.SIGINT]  # nothing left held
