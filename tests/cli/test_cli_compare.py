"""``mavdq compare`` and ``mavdq report`` at the command line: a tiny campaign flown and
written, its tables printed again from the files, its figures drawn; bad input is one
line and exit 2 before anything flies."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from mavdq.campaign import files
from mavdq.cli import main
from mavdq.control.registry import CONTROLLERS
from short_missions import write_short_hover


@pytest.mark.realtime  # the campaign's process pool
def test_compare_flies_writes_prints_and_reports_a_tiny_campaign(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    mission = write_short_hover(tmp_path)
    out = tmp_path / "campaign"
    code = main([
        "compare", str(mission), "--controllers", "paper,nominal", "--scenarios", "calm",
        "--seeds", "1", "--workers", "2", "--out", str(out), "--quiet", "--logs",
    ])  # fmt: skip
    printed = capsys.readouterr().out
    assert code == 0
    assert "hover_short · calm: errors against the truth (axes_true)" in printed
    document = json.loads((out / files.JSON_NAME).read_text())
    assert [row["controller"] for row in document["rows"]] == ["paper", "nominal"]
    assert document["run"]["workers"] == 2 and document["run"]["flight_s"] == 14.0
    header = (out / files.CSV_NAME).read_text().splitlines()[0].split(",")
    assert header[:5] == ["mission", "controller", "scenario", "seed", "passed"]
    assert "axes_true.z.steady_max_abs" in header and "axes.z.steady_max_abs" in header

    assert main(["compare", "--from", str(out), "--errors", "estimate"]) == 0
    assert "errors against the estimate (axes)" in capsys.readouterr().out
    assert main(["report", str(out)]) == 0
    [png] = out.glob("*.png")
    assert png.name == "campaign-hover_short.png" and png.stat().st_size > 10_000
    # --logs: each flight's folder as mavdq fly writes it
    kept = out / "flights" / "hover_short-nominal-calm-0"
    assert {p.name for p in kept.iterdir()} == {"flight.csv", "flight.tlog", "report.json"}
    assert (
        json.loads((kept / "report.json").read_text())["axes_true"]["z"]["rms"]
        == (document["rows"][1]["axes_true.z.rms"])
    )


@pytest.mark.parametrize(
    ("args", "message"),
    [
        (["--controllers", "paper,nope"], "--controllers: no 'nope'; expected one of"),
        (["--scenarios", "calm,hurricane"], "--scenarios: no 'hurricane'; expected one of"),
        (["--seeds", "0"], "--seeds 0: expected a whole number >= 1"),
        (["--workers", "0"], "--workers 0: expected a whole number >= 1"),
        (["--cluster", ""], "--cluster: expected a scheduler's address"),
    ],
)
def test_compare_refuses_bad_input_in_one_line_before_flying(
    tmp_path: Path, capsys: pytest.CaptureFixture[str], args: list[str], message: str
) -> None:
    mission = write_short_hover(tmp_path)
    assert main(["compare", str(mission), "--out", str(tmp_path / "out"), *args]) == 2
    err = capsys.readouterr().err.strip()
    assert err.startswith("mavdq: error: ") and message in err and "\n" not in err
    assert not (tmp_path / "out").exists()


def test_an_out_folder_that_holds_a_campaign_or_cannot_be_made_is_refused_before_flying(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    """A rerun into the same --out (or one stopped at once) would overwrite a whole
    campaign with its own few rows; a folder that cannot be made would be found only
    after every flight had flown, and lose them all."""
    mission = write_short_hover(tmp_path)
    _stopped_campaign(tmp_path / "kept")
    before = (tmp_path / "kept" / files.CSV_NAME).read_bytes()
    assert main(["compare", str(mission), "--out", str(tmp_path / "kept")]) == 2
    err = capsys.readouterr().err
    assert "holds a campaign already (campaign.csv)" in err and "\n" not in err.strip()
    assert (tmp_path / "kept" / files.CSV_NAME).read_bytes() == before
    (tmp_path / "a-file").write_text("")
    assert main(["compare", str(mission), "--out", str(tmp_path / "a-file" / "x")]) == 2
    assert "cannot make the folder" in capsys.readouterr().err


def _session_members(session: int) -> list[int]:
    """The processes still in ``session`` (the workers leave the process group, not it)."""
    members = []
    for stat in Path("/proc").glob("[0-9]*/stat"):
        try:
            fields = stat.read_text().rsplit(")", 1)[1].split()
        except OSError:  # gone meanwhile
            continue
        if int(fields[3]) == session:  # after ") state ppid pgrp session"
            members.append(int(stat.parent.name))
    return members


IGNORING_SIGHUP = (
    "import signal, sys; signal.signal(signal.SIGHUP, signal.SIG_IGN); "
    "from mavdq.cli import main; sys.exit(main(sys.argv[1:]))"
)
"""``mavdq`` under ``nohup``: started with SIGHUP ignored"""


@pytest.mark.realtime  # mavdq compare as a subprocess, stopped by signals
@pytest.mark.skipif(not Path("/proc/self/stat").exists(), reason="reads /proc")
@pytest.mark.parametrize(
    "signals",
    [(signal.SIGTERM,), (signal.SIGTERM, signal.SIGINT), (signal.SIGHUP,)],
    ids=["sigterm", "twice", "sighup-ignored"],
)
def test_a_signalled_campaign_keeps_what_it_flew_and_leaves_no_process(
    tmp_path: Path, signals: tuple[signal.Signals, ...]
) -> None:
    """SIGTERM (timeout, a batch scheduler) stops a campaign as Ctrl-C does: exit 130,
    the finished flights kept. A second signal ends it at once instead of waiting on the
    flights in progress (it used to hang): whatever it kept, nothing is left running.
    Under nohup (SIGHUP ignored) a hang-up changes nothing: the campaign flies on."""
    ignoring = signals == (signal.SIGHUP,)
    mission = write_short_hover(tmp_path)
    out = tmp_path / "campaign"
    seeds = 12 if ignoring else 40
    mavdq = ["-c", IGNORING_SIGHUP] if ignoring else ["-m", "mavdq"]
    compare = subprocess.Popen(
        [sys.executable, *mavdq, "compare", str(mission), "--controllers", "paper",
         "--scenarios", "calm", "--seeds", str(seeds), "--workers", "2", "--logs",
         "--quiet", "--out", str(out)],
        start_new_session=True, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True,
    )  # fmt: skip
    try:
        deadline = time.monotonic() + 60.0
        while not list(out.glob("flights/*/report.json")) and compare.poll() is None:
            assert time.monotonic() < deadline, "no flight finished within 60 s"
            time.sleep(0.05)
        for number in signals:
            compare.send_signal(number)
            time.sleep(0.02)
        _, err = compare.communicate(timeout=120.0)
    finally:
        if compare.poll() is None:
            os.killpg(compare.pid, signal.SIGKILL)
    deadline = time.monotonic() + 10.0
    while _session_members(compare.pid) and time.monotonic() < deadline:
        time.sleep(0.1)
    assert _session_members(compare.pid) == []
    if ignoring:
        assert compare.returncode == 0, err
        document = json.loads((out / files.JSON_NAME).read_text())
        assert document["run"].get("complete", True) and len(document["rows"]) == seeds
        return
    assert compare.returncode == 130, err
    if len(signals) > 1 and not (out / files.JSON_NAME).exists():
        return  # the second signal came before any row reached the main process
    document = json.loads((out / files.JSON_NAME).read_text())
    assert document["run"]["complete"] is False and 1 <= len(document["rows"]) < seeds, err


@pytest.mark.realtime  # mavdq compare as a subprocess, stopped as it starts
@pytest.mark.skipif(not Path("/proc/self/stat").exists(), reason="reads /proc")
def test_a_campaign_stopped_as_it_starts_leaves_no_folder_and_no_process(tmp_path: Path) -> None:
    """SIGTERM at any moment of the start (imports, the folder made, the pool starting):
    the folders made for --out go again unless a flight was kept in them, and no process
    of the campaign is left (it used to leave an empty folder, killed outright)."""
    mission = write_short_hover(tmp_path)
    for k, delay in enumerate((0.2, 0.5, 0.8, 1.1)):
        top = tmp_path / f"run{k}"
        out = top / "a" / "campaign"
        compare = subprocess.Popen(
            [sys.executable, "-m", "mavdq", "compare", str(mission), "--controllers", "paper",
             "--scenarios", "calm", "--seeds", "40", "--workers", "2", "--quiet",
             "--out", str(out)],
            start_new_session=True, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE,
            text=True,
        )  # fmt: skip
        try:
            time.sleep(delay)
            compare.send_signal(signal.SIGTERM)
            _, err = compare.communicate(timeout=60.0)
        finally:
            if compare.poll() is None:
                os.killpg(compare.pid, signal.SIGKILL)
        assert compare.returncode in (130, -signal.SIGTERM), (delay, compare.returncode, err)
        if not (out / files.JSON_NAME).exists():
            assert not top.exists(), (delay, list(top.rglob("*")))
        deadline = time.monotonic() + 10.0
        while _session_members(compare.pid) and time.monotonic() < deadline:
            time.sleep(0.1)
        assert _session_members(compare.pid) == [], delay


def test_compare_names_every_registered_controller_and_from_refuses_flying_options(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    assert main(["compare", "hover", "--from", str(tmp_path)]) == 2
    assert "--from prints a campaign already flown: drop MISSION" in capsys.readouterr().err
    # options that chose the flights would be silently ignored: refused as well
    assert main(["compare", "--from", str(tmp_path), "--controllers", "paper", "--seeds", "3"]) == 2
    assert "already flown: drop --controllers, --seeds" in capsys.readouterr().err
    # a value given is given, the default's own too (it was taken for not given)
    flying = ["--scenarios", "default", "--seeds", "20", "--autopilot", "px4"]
    assert main(["compare", "--from", str(tmp_path), *flying]) == 2
    assert "already flown: drop --scenarios, --seeds, --autopilot" in capsys.readouterr().err
    assert main(["compare", "--from", str(tmp_path)]) == 2
    assert "no campaign.json or campaign.csv" in capsys.readouterr().err
    assert main(["compare", "hover", "--controllers", "x", "--out", str(tmp_path)]) == 2
    err = capsys.readouterr().err
    assert all(name in err for name in CONTROLLERS)


def _stopped_campaign(folder: Path, *, error: str = "") -> None:
    """What Ctrl-C leaves: 3 of 8 planned flights, ``run.complete`` false (rows made up)."""
    from mavdq.campaign.plan import FlightSpec
    from mavdq.campaign.run import failed_row, report_row

    report = {
        "passed": True, "duration_s": 7.0, "failsafes": [], "criteria_missed": [],
        "loop": {"ticks": 1, "late_ticks": 0, "stale_ticks": 0},
        "axes_true": {"x": {"rms": 0.01, "max_abs": 0.02, "steady_max_abs": 0.02}},
    }  # fmt: skip
    rows = [report_row(FlightSpec("hover", "paper", "wind", s), report) for s in (0, 1)]
    rows.append(report_row(FlightSpec("hover", "cascade", "wind", 0), report))
    if error:
        rows[-1] = failed_row(FlightSpec("hover", "cascade", "wind", 0), error)
    plan = {"missions": {"hover": "missions/hover.yaml"}, "controllers": ["paper", "cascade"],
            "scenarios": ["wind"], "seeds": [0, 1, 2, 3]}  # fmt: skip
    run = {"flights": 3, "planned": 8, "complete": False}
    files.write(folder, files.Campaign(rows, plan, run))


def test_a_stopped_campaign_read_back_says_what_it_lacks(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    _stopped_campaign(tmp_path)
    assert main(["compare", "--from", str(tmp_path)]) == 0
    captured = capsys.readouterr()
    assert "an incomplete campaign: 3 of 8 planned flights (stopped)" in captured.err
    assert "hover · paper · wind (2 seeds), hover · cascade · wind (3 seeds)" in captured.err
    assert "the means are over different numbers of flights: paper 2, cascade 1" in " ".join(
        captured.out.split()
    )
    assert main(["report", str(tmp_path), "--out", str(tmp_path / "figures")]) == 0
    assert "an incomplete campaign" in capsys.readouterr().err


def test_a_campaign_read_back_with_failed_flights_exits_1_as_its_run_did(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    _stopped_campaign(tmp_path, error="RuntimeError: boom")
    assert main(["compare", "--from", str(tmp_path)]) == 1
    assert "flights that failed to fly: cascade 1" in " ".join(capsys.readouterr().out.split())
