"""Campaigns: the combinations, one flight's row, the files, the tables, and the same rows
from the local process pool and from a Dask cluster.

Flights are the short hover of tests/short_missions.py (7 s of mission) in lockstep;
the pool and the cluster start processes, so those tests are ``realtime``.
"""

from __future__ import annotations

import dataclasses
import math
import os
import signal
import subprocess
import sys
import threading
import time
from pathlib import Path

import pytest

from mavdq.campaign import files
from mavdq.campaign.plan import CampaignPlan, FlightSpec, MissionInput
from mavdq.campaign.pool import StopRequest, handling_signals, run_cluster, run_local
from mavdq.campaign.run import COLUMNS, Row, failed_row, fly_one, report_row
from mavdq.campaign.table import aggregate, render
from mavdq.config import load_controller_config
from mavdq.mission import load_mission
from mavdq.mission.loader import mission_config_path
from mavdq.service.flight import FlightPlan, SilentUi
from mavdq.service.runner import LinkChoice, fly
from short_missions import write_short_hover


def _plan(tmp_path: Path, controllers: tuple[str, ...], scenarios: tuple[str, ...],
          seeds: tuple[int, ...]) -> CampaignPlan:  # fmt: skip
    path = write_short_hover(tmp_path)
    mission = load_mission(path)
    config_path = mission_config_path(path, mission)
    entry = MissionInput(
        mission.name, mission, str(path), load_controller_config(config_path), str(config_path)
    )
    return CampaignPlan((entry,), controllers, scenarios, seeds)


def _same(a: list[Row], b: list[Row]) -> bool:
    """Equal bit for bit (NaN equal to NaN: a figure no flight has)."""

    def key(row: Row) -> list[object]:
        return [
            "nan" if isinstance(v, float) and math.isnan(v) else (type(v).__name__, v)
            for v in (row[name] for name in COLUMNS)
        ]

    return [key(r) for r in a] == [key(r) for r in b]


def test_the_plan_flies_every_combination_grouped_as_the_tables_read_them(
    tmp_path: Path,
) -> None:
    plan = _plan(tmp_path, ("paper", "nominal"), ("calm", "wind"), (0, 1))
    flights = plan.flights()
    assert len(flights) == 8 == len(set(flights))
    assert flights[:3] == [
        FlightSpec("hover_short", "paper", "calm", 0),
        FlightSpec("hover_short", "paper", "calm", 1),
        FlightSpec("hover_short", "nominal", "calm", 0),
    ]
    assert plan.describe()["controllers"] == ["paper", "nominal"]


def test_a_flight_row_is_what_fly_reports_and_repeats_bit_for_bit(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    plan = _plan(tmp_path / "mission", ("paper",), ("default",), (3,))
    [spec] = plan.flights()
    monkeypatch.chdir(tmp_path)
    first, again = fly_one(plan, spec), fly_one(plan, spec)
    assert _same([first], [again])
    assert sorted(p.name for p in tmp_path.iterdir()) == ["mission"]  # no tlog, no CSV
    assert first["error"] == "" and first["ticks"] > 0
    assert math.isfinite(float(first["axes_true.x.rms"]))
    # ``mavdq fly`` of the same flight: the mock built from the files, logs on
    entry = plan.mission(spec.mission)
    flight = FlightPlan(
        mission=entry.mission, mission_path=entry.mission_path, config=entry.config,
        config_path=entry.config_path, log_dir=tmp_path / "fly", arm_allowed=True,
        builtin_mock=True, controller=spec.controller,
    )  # fmt: skip
    link = LinkChoice(url=None, mock_scenario=spec.scenario, mock_seed=spec.seed)
    assert _same([report_row(spec, fly(flight, link, SilentUi()).report)], [first])


def test_a_campaign_flies_the_ardupilot_mock_setting_its_guided_parameters(
    tmp_path: Path,
) -> None:
    """`compare --autopilot ardupilot`: the mock boots as ArduPilot does (GUID_OPTIONS 0),
    so every flight failed on the parameter check before the campaign set them."""
    plan = dataclasses.replace(
        _plan(tmp_path, ("paper",), ("default",), (0,)), autopilot="ardupilot"
    )
    [spec] = plan.flights()
    row = fly_one(plan, spec)
    assert row["error"] == "" and row["ticks"] > 0, row["error"]
    assert row["passed"] is True, row


def test_the_files_give_back_the_rows_bit_for_bit(tmp_path: Path) -> None:
    spec = FlightSpec("hover_short", "paper", "calm", 0)
    report = {
        "passed": True, "duration_s": 7.0, "failsafes": ["a, with a comma"],
        "criteria_missed": [], "loop": {"ticks": 1300, "late_ticks": 1, "stale_ticks": 0},
        "axes": {"x": {"rms": 0.1 / 3, "max_abs": 1e-17, "steady_max_abs": 2.0**-40}},
        "axes_true": {"yaw": {"rms": 1.2345678901234567, "max_abs": 3.0, "steady_max_abs": 0.5}},
    }  # fmt: skip
    rows = [report_row(spec, report), failed_row(FlightSpec("m", "nominal", "wind", 1), "boom")]
    campaign = files.Campaign(rows, {"controllers": ["paper"]}, {"wall_s": 1.5})
    files.write(tmp_path, campaign)
    assert files.is_campaign(tmp_path)
    from_json = files.read(tmp_path)
    assert _same(from_json.rows, rows) and from_json.run == {"wall_s": 1.5}
    (tmp_path / files.JSON_NAME).unlink()
    assert _same(files.read(tmp_path).rows, rows)  # the CSV alone


def _row(controller: str, scenario: str, seed: int, x_rms: float) -> Row:
    report = {
        "passed": True, "duration_s": 7.0, "failsafes": [], "criteria_missed": [],
        "loop": {"ticks": 1, "late_ticks": 0, "stale_ticks": 0},
        "axes": {axis: {"rms": 1.0, "max_abs": 1.0, "steady_max_abs": 1.0}
                 for axis in ("x", "y", "z", "yaw")},
        "axes_true": {"x": {"rms": x_rms, "max_abs": x_rms, "steady_max_abs": 2 * x_rms},
                      "y": {"rms": 0.01, "max_abs": 0.01, "steady_max_abs": 0.01}},
    }  # fmt: skip
    return report_row(FlightSpec("m", controller, scenario, seed), report)


def test_the_table_takes_mean_and_p95_over_seeds_and_the_best_margin() -> None:
    rows = [_row("paper", "calm", s, v) for s, v in enumerate((0.1, 0.2, 0.3))]
    rows += [_row("nominal", "calm", s, v) for s, v in enumerate((0.4, 0.4, 0.4))]
    [group] = aggregate(rows)
    paper = group.stats["x", "paper", "rms"]
    assert paper.mean == pytest.approx(0.2) and paper.count == 3
    assert paper.p95 == pytest.approx(0.29)  # linear between the order statistics
    assert group.margins["x", "rms"].best == "paper"
    assert group.margins["x", "rms"].percent == pytest.approx(50.0)
    assert ("y", "rms") not in group.margins  # a tie is nobody's margin
    estimate = aggregate(rows, "axes")[0]
    assert estimate.stats["x", "paper", "rms"].mean == 1.0 and not estimate.margins
    from rich.console import Console

    console = Console(record=True, width=160)
    render([group], console)
    text = console.export_text()
    assert "against the truth (axes_true)" in text and "rms 50 %" in text


@pytest.mark.realtime  # a process pool and a Dask cluster: processes and loopback sockets
def test_the_local_pool_and_a_dask_cluster_give_the_same_rows(tmp_path: Path) -> None:
    from distributed import LocalCluster

    plan = _plan(tmp_path, ("paper", "nominal"), ("calm", "noisy"), (1,))
    specs = plan.flights()
    seen: list[int] = []
    local = run_local(plan, specs, workers=2, on_row=lambda i, _row: seen.append(i))
    assert sorted(seen) == list(range(len(specs)))
    assert [(r["controller"], r["scenario"]) for r in local] == [
        (s.controller, s.scenario) for s in specs
    ]
    assert all(r["error"] == "" for r in local)
    with LocalCluster(
        n_workers=1, threads_per_worker=1, processes=True, host="127.0.0.1",
        scheduler_port=0, dashboard_address=":0",  # (None still serves HTTP on 8787)
    ) as cluster:  # fmt: skip
        remote = run_cluster(plan, specs, address=cluster.scheduler_address)
    assert _same(local, remote)


@pytest.mark.realtime  # a process pool
def test_a_stopped_local_campaign_hands_on_every_flight_that_finished(tmp_path: Path) -> None:
    """Ctrl-C (here: raised in the main process as the first row arrives): the flights
    still in the workers fly to their end, and their rows reach ``on_row`` too, so the
    partial campaign keeps them rather than flying them for nothing."""
    plan = _plan(tmp_path, ("paper",), ("calm",), tuple(range(8)))
    specs = plan.flights()
    seen: list[int] = []

    def on_row(index: int, row: Row) -> None:
        assert row["error"] == "", row["error"]
        seen.append(index)
        if len(seen) == 1:
            raise KeyboardInterrupt

    with pytest.raises(KeyboardInterrupt):
        run_local(plan, specs, workers=2, on_row=on_row)
    # The other worker's flight at least, and the one queued behind each (call queue).
    assert len(seen) >= 2 and len(set(seen)) == len(seen) < len(specs), seen


@pytest.mark.realtime  # a process pool
def test_a_signal_to_the_local_pool_is_a_stop_at_its_loop_that_keeps_the_flights_in_progress(
    tmp_path: Path,
) -> None:
    """SIGTERM as the first row arrives: the pool's handler only counts it, and the pool's
    loop raises KeyboardInterrupt once the flights in the workers have flown to their end
    and reached ``on_row``; the process's own handler is back afterwards."""
    plan = _plan(tmp_path, ("paper",), ("calm",), tuple(range(8)))
    seen: list[int] = []

    def on_row(index: int, row: Row) -> None:
        seen.append(index)
        if len(seen) == 1:
            signal.raise_signal(signal.SIGTERM)  # to the handler run_local installed

    before = signal.getsignal(signal.SIGTERM)
    with pytest.raises(KeyboardInterrupt):
        run_local(plan, plan.flights(), workers=2, on_row=on_row)
    assert signal.getsignal(signal.SIGTERM) is before
    assert len(seen) >= 2 and len(set(seen)) == len(seen) < 8, seen


@pytest.mark.realtime  # a process pool, and a timer thread that signals this process
@pytest.mark.parametrize("delay_s", [0.05, 0.3])
def test_ctrl_c_while_the_local_pool_starts_is_a_keyboard_interrupt_and_nothing_else(
    tmp_path: Path, delay_s: float
) -> None:
    """Ctrl-C at any moment of the pool's start (the fork server, the manager thread, the
    first submits) ends the campaign with KeyboardInterrupt: raised from the signal
    handler in the middle of concurrent.futures it left the pool half-started, and its
    shutdown failed with "cannot join thread before it is started". The caller's handler
    (as compare's) takes the signal from before the timer starts to after it is done."""
    plan = _plan(tmp_path, ("paper",), ("calm",), tuple(range(6)))
    stop = StopRequest()
    timer = threading.Timer(delay_s, os.kill, (os.getpid(), signal.SIGINT))
    with handling_signals(stop):
        timer.start()
        try:
            with pytest.raises(KeyboardInterrupt):
                run_local(plan, plan.flights(), workers=2, stop=stop)
        finally:
            timer.cancel()
            timer.join()
    assert stop.count == 1
    assert signal.getsignal(signal.SIGINT) is signal.default_int_handler


STOPPED_IN_AN_EXEC = """
import signal, sys
from mavdq.campaign.pool import StopRequest, handling_signals

stop = StopRequest()
try:
    with handling_signals(stop):
        # where a signal often lands while a module imports: the exec that makes a
        # dataclass's __init__ or a named tuple's __new__
        exec("import signal; signal.raise_signal(signal.SIGTERM)")
        stop.check()
except KeyboardInterrupt:
    sys.exit(130)
"""


@pytest.mark.realtime  # a Python subprocess
def test_a_stop_that_lands_in_an_exec_still_exits_130_not_by_sigint(tmp_path: Path) -> None:
    """Run as ``python -m`` (as ``python -m mavdq compare`` is), a KeyboardInterrupt
    raised by a signal handler inside ``exec`` marks the interpreter, and it ends by
    SIGINT (-2) even though the interrupt was caught and the program exits 130: CPython's
    flag for an unhandled Ctrl-C is set where the exec's code returns. The campaign's
    handler raises nothing, so the exit is the program's own."""
    (tmp_path / "stopped_in_an_exec.py").write_text(STOPPED_IN_AN_EXEC)
    ran = subprocess.run(
        [sys.executable, "-m", "stopped_in_an_exec"],
        cwd=tmp_path, capture_output=True, text=True, timeout=60.0, check=False,
    )  # fmt: skip
    assert ran.returncode == 130, (ran.returncode, ran.stderr)


@pytest.mark.realtime  # a Dask cluster: processes and loopback sockets
def test_a_stopped_cluster_campaign_hands_on_every_flight_that_finished(tmp_path: Path) -> None:
    """Ctrl-C as the first row arrives, once the cluster has flown every flight: each one
    that finished reaches ``on_row`` (cancelling first marked them all cancelled)."""
    from distributed import LocalCluster, default_client

    plan = _plan(tmp_path, ("paper",), ("calm",), tuple(range(3)))
    specs = plan.flights()
    seen: list[int] = []
    with LocalCluster(
        n_workers=1, threads_per_worker=1, processes=True, host="127.0.0.1",
        scheduler_port=0, dashboard_address=":0",  # (None still serves HTTP on 8787)
    ) as cluster:  # fmt: skip

        def flown() -> int:
            """flights finished as run_cluster's own client sees them: the scheduler knows a
            result a moment before its report reaches the client, whose view the stop acts
            on (run_cluster's client is the newest, so the default)"""
            states = [s for key, s in default_client().futures.items() if "fly_one" in str(key)]
            return sum(state.status == "finished" for state in states)

        def on_row(index: int, row: Row) -> None:
            seen.append(index)
            if len(seen) == 1:
                deadline = time.monotonic() + 120.0
                while flown() < len(specs) and time.monotonic() < deadline:
                    time.sleep(0.1)
                raise KeyboardInterrupt

        with pytest.raises(KeyboardInterrupt):
            run_cluster(plan, specs, address=cluster.scheduler_address, on_row=on_row)
    assert sorted(seen) == list(range(len(specs))), seen
