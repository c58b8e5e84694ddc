"""``mavdq fly MISSION``: fly a mission and judge it against its criteria.

Exit codes: 0 passed, 1 flew but missed its criteria (or a failsafe fired),
2 bad input or could not connect, 130 interrupted before take-off.

A serial link whose baud rate cannot carry the loop's messages is refused before
connecting (exit 2, with the numbers and the fix): the same no-go ``mavdq preflight``
gives that link. A link loss ends the flight unless ``--resume`` (service/link_watch.py).
"""

from __future__ import annotations

import argparse
import math
from pathlib import Path
from typing import TYPE_CHECKING

from mavdq.cli.common import (
    ConsoleUi,
    add_link_options,
    add_mock_options,
    check_creatable,
    check_system_ids,
    lasting_console,
    link_choice,
    new_flight_folder,
)
from mavdq.control.names import CONTROLLER_NAMES, DEFAULT_CONTROLLER
from mavdq.errors import UserError

if TYPE_CHECKING:
    from mavdq.cli.common import Subparsers
    from mavdq.config.schema import ControllerConfig
    from mavdq.link.connection import ConnectionSpec
    from mavdq.mission.schema import Criteria
    from mavdq.service.flight import FlightOutcome


def register(subparsers: Subparsers) -> None:
    parser = subparsers.add_parser(
        "fly",
        help="fly a mission (built-in mock unless --connect)",
        description="Fly a mission with the decoupled robust controller. Without --connect "
        "it flies the built-in mock autopilot in lockstep, faster than real time.",
    )
    parser.add_argument(
        "mission", help="mission file, e.g. missions/hover.yaml, or a shipped mission's name: hover"
    )
    parser.add_argument(
        "--config",
        help="controller config file or shipped name, e.g. x650 (default: the one the mission "
        "names)",
    )
    add_link_options(parser, verb="fly", builtin_mock=True)
    parser.add_argument(
        "--arm", action="store_true", help="allow arming a vehicle that is not the built-in mock"
    )
    parser.add_argument(
        "--set-params",
        action="store_true",
        help="set the parameters mavdq needs where they are not as it needs them: PX4 "
        "COM_OF_LOSS_T into link.px4's bounds; ArduPilot GUID_OPTIONS bit 3 and GUID_TIMEOUT "
        "into link.ardupilot's bounds. Never COM_RCL_EXCEPT: whether RC loss should end "
        "OFFBOARD is the pilot's choice (preflight warns when RC is connected and bit 2 is "
        "clear; with no RC at all PX4 needs nothing)",
    )
    parser.add_argument(
        "--set-param",
        action="append",
        type=_param_assignment,
        default=[],
        metavar="NAME=VALUE",
        help="set this autopilot parameter (confirmed by its echo) before the checks, as "
        "'param set NAME VALUE' would; repeatable, e.g. --set-param COM_RCL_EXCEPT=4 to "
        "keep OFFBOARD through an RC loss on PX4",
    )
    parser.add_argument(
        "--report", type=Path, metavar="FILE.json", help="also write the report here"
    )
    parser.add_argument(
        "--log-dir",
        type=Path,
        default=Path("flights"),
        help="folder for flight logs (default: flights/)",
    )
    add_mock_options(parser)
    parser.add_argument("--quiet", action="store_true", help="no progress line, only the summary")
    parser.add_argument(
        "--controller",
        choices=sorted(CONTROLLER_NAMES),
        default=DEFAULT_CONTROLLER,
        help="; ".join(
            f"{name}: {what}" + (" (default)" if name == DEFAULT_CONTROLLER else "")
            for name, what in CONTROLLER_NAMES.items()
        ),
    )
    parser.add_argument(
        "--backend",
        choices=("pymavlink", "mavsdk"),
        default="pymavlink",
        help="telemetry and setpoints through mavdq's own link (default) or MAVSDK (PX4 only, "
        "needs --connect; docs/mavsdk.md)",
    )
    parser.add_argument(
        "--resume",
        action="store_true",
        help="after a link loss, re-enter offboard when the link returns, if the vehicle is "
        "still armed, airborne and in the mode the loss left it in (default: end the flight)",
    )
    parser.set_defaults(handler=run)


def _summary(outcome: FlightOutcome, criteria: Criteria) -> None:
    from rich.table import Table

    report = outcome.report
    console = lasting_console()  # a dead stdout must not replace the flight's exit code
    verdict = "[green]PASSED[/green]" if report["passed"] else "[red]FAILED[/red]"
    table = Table(
        title=f"{report['mission']} on {report['autopilot']} ({report['config']}): {verdict}"
    )
    for column in ("axis", "rms", "max |e|", "steady max |e|", "criterion"):
        table.add_column(column, justify="right")
    for axis, values in report["axes"].items():
        unit = "°" if axis == "yaw" else " m"
        bound = getattr(criteria.steady_max_abs, "yaw_deg" if axis == "yaw" else axis)
        ok = bound is None or values["steady_max_abs"] <= bound
        table.add_row(
            axis,
            _fmt(values["rms"], unit),
            _fmt(values["max_abs"], unit),
            ("" if ok else "[red]") + _fmt(values["steady_max_abs"], unit),
            f"≤ {bound:g}{unit}" if bound is not None else "—",
        )
    console.print(table)
    loop = report["loop"]
    console.print(
        f"loop {loop['rate_hz']:g} Hz: {loop['ticks']} ticks, {loop['late_ticks']} late, "
        f"{loop['overruns']} overruns; compute p50 {loop['tick_compute_us_p50']:.1f} µs; "
        f"telemetry→setpoint p50 {loop['latency_ms_p50']:.3f} ms, "
        f"p99 {loop['latency_ms_p99']:.3f} ms",
        highlight=False,
    )
    for miss in report["criteria_missed"]:
        console.print(f"[red]missed[/red]: {miss}", highlight=False)
    for failsafe in report["failsafes"]:
        console.print(f"[yellow]failsafe[/yellow]: {failsafe}", highlight=False)
    console.print(f"flight log: {outcome.log_dir}", highlight=False)


def _fmt(value: float, unit: str) -> str:
    return "—" if not math.isfinite(value) else f"{value:.3f}{unit}"


def _serial_budget(
    spec: ConnectionSpec | None, config: ControllerConfig, signing: bool, ui: ConsoleUi
) -> None:
    """On a serial link, say what the loop needs of it; refuse before connecting when the
    baud rate cannot carry it: the no-go ``mavdq preflight`` reports for the same link,
    counting the signature bytes too when signing."""
    from mavdq.link.connection import SerialSpec

    if not isinstance(spec, SerialSpec):
        return
    from mavdq.preflight import load_preflight_settings
    from mavdq.preflight.budget import UART_BITS_PER_BYTE, baud_fix, budget_kwargs, link_budget

    settings = load_preflight_settings()
    kwargs = {**budget_kwargs(config, settings), "signing": signing}
    rate = config.loop_rate_hz
    budget = link_budget(spec.baud, rate, **kwargs)
    raw = spec.baud / UART_BITS_PER_BYTE
    numbers = (
        f"serial link at {spec.baud} baud: the {rate:g} Hz loop needs "
        f"{budget.bytes_per_s_needed:.0f} B/s{' signed' if signing else ''} of "
        f"{raw:.0f} B/s ({budget.bytes_per_s_needed / raw:.0%}; at most "
        f"{settings.serial_max_utilisation:.0%}, configs/preflight.yaml)"
    )
    if not budget.fits:
        raise UserError(f"{numbers}: does not fit, not flying; {baud_fix(spec.baud, rate, kwargs)}")
    ui.status(numbers)


def _param_assignment(text: str) -> tuple[str, float]:
    """``NAME=VALUE`` of --set-param (a parameter name is 1..16 ASCII characters)."""
    name, sep, value = text.partition("=")
    name = name.strip()
    if not sep or not name or len(name) > 16 or not name.isascii():
        raise argparse.ArgumentTypeError(
            f"{text!r}: expected NAME=VALUE with a 1..16 character name, e.g. COM_RCL_EXCEPT=4"
        )
    try:
        number = float(value)
    except ValueError:
        number = math.nan
    if not math.isfinite(number):
        raise argparse.ArgumentTypeError(f"{text!r}: {value!r} is not a finite number")
    return name, number


def _check_options(args: argparse.Namespace) -> None:
    """Option mistakes argparse cannot see, each one line."""
    check_system_ids(args)
    if args.set_param and args.backend == "mavsdk":
        raise UserError(
            "--set-param sets parameters of any type over mavdq's own link: drop "
            "--backend mavsdk, or set them on the autopilot's shell first"
        )


def _check_outputs(log_dir: Path, report: Path | None) -> None:
    """Refuse before flying what could not be written after it (nothing is made here)."""
    if report is not None:
        if report.is_dir():
            raise UserError(f"--report {report}: is a folder; expected a file name, e.g. out.json")
        check_creatable("--report", report, in_place=True)
    check_creatable("--log-dir", log_dir)


def run(args: argparse.Namespace) -> int:
    from mavdq.config import load_controller_config
    from mavdq.config.loader import resolve_path
    from mavdq.link.connection import parse_connection
    from mavdq.mission import load_mission
    from mavdq.mission.loader import mission_config_path
    from mavdq.service.flight import FlightPlan
    from mavdq.service.runner import check_link, fly, held_signals, write_report

    _check_options(args)
    mission_path = resolve_path(args.mission, kind="missions")
    mission = load_mission(mission_path)
    config_path = (
        resolve_path(args.config, kind="configs")
        if args.config
        else mission_config_path(mission_path, mission)
    )
    config = load_controller_config(config_path)
    link = link_choice(args, args.backend)
    builtin = args.connect is None
    log_dir = new_flight_folder(args.log_dir, mission.name)
    _check_outputs(log_dir, args.report)
    plan = FlightPlan(
        mission=mission,
        mission_path=str(mission_path),
        config=config,
        config_path=str(config_path),
        log_dir=log_dir,
        arm_allowed=builtin or args.arm,
        set_params=args.set_params,
        forced_autopilot=None if builtin else args.autopilot,
        builtin_mock=builtin,
        controller=args.controller,
        connection=None if builtin else parse_connection(args.connect, args.baud),
        resume=args.resume,
        param_sets=tuple(args.set_param),
    )
    check_link(plan, link)  # before the serial budget: a backend refusal names the option
    ui = ConsoleUi(args.quiet)
    _serial_budget(plan.connection, config, link.signing is not None, ui)
    with held_signals():  # a Ctrl-C once the flight has flown waits for its report
        try:
            outcome = fly(plan, link, ui)
        finally:
            ui.end_progress()
        try:
            write_report(outcome, args.report)
        except OSError as exc:
            raise UserError(f"cannot write the report: {exc.filename}: {exc.strerror}") from None
        _summary(outcome, mission.criteria)
    return outcome.exit_code
