"""``mavdq identify [--connect URL --arm] [--out CONFIG]``: fly the identification flight
(take off under the decoupled controller, hover, excite each channel in turn with doublets
and a multisine, land as ``fly`` does), record it as ``fly`` records a flight, and fit the
rate-level channel models of DESIGN §2 from it. ``mavdq identify --log FLIGHT_DIR`` fits
a flight already flown (flight.csv, or its flight.tlog alone) without flying.

Without ``--connect`` (and without ``--log``) it flies the built-in mock, like ``fly``.

Exit 0 every requested channel fitted; 1 a channel refused (input never moved, too little
excitation, VAF below the threshold, its excitation cut short by a limit: one line
each), no config written; 2 bad input (no such folder, no log in it, a truncated or
foreign log, a config without an ``excitation:`` section for a flight)."""

from __future__ import annotations

import argparse
import sys
from pathlib import Path
from typing import TYPE_CHECKING, Any

from mavdq.cli.common import (
    add_link_options,
    add_mock_options,
    check_out_file,
    check_system_ids,
    link_choice,
    move_into_place,
    new_flight_folder,
)
from mavdq.errors import UserError

if TYPE_CHECKING:
    from collections.abc import Callable

    from mavdq.cli.common import ConsoleUi, Subparsers
    from mavdq.control.base import Controller
    from mavdq.identify.excited import ExcitedController
    from mavdq.identify.fit import ChannelFit
    from mavdq.link.connection import ConnectionSpec
    from mavdq.model.channel_model import ChannelName
    from mavdq.service.flight import SilentUi
    from mavdq.service.runner import LinkChoice

CHANNEL_NAMES: tuple[ChannelName, ...] = ("x", "y", "yaw", "z")


def register(subparsers: Subparsers) -> None:
    parser = subparsers.add_parser(
        "identify",
        help="fly an identification flight (or read one: --log) and fit the channel models "
        "(rate-loop τ and delay, b1, b_z, hover thrust)",
        description="Fit DESIGN §2's rate-level channel models: fly the identification "
        "flight (the config's excitation: section; the built-in mock unless --connect) or "
        "read a flight folder written by `mavdq fly` (--log: flight.csv, or flight.tlog), "
        "then per channel the parameters, 95 % intervals, the delay, and the VAF on the "
        "held-out last 30 %; write a config with them.",
    )
    parser.add_argument(
        "--log",
        metavar="FLIGHT",
        help="fit this flight instead of flying: its folder, its flight.csv or a .tlog",
    )
    parser.add_argument(
        "--config",
        default="x650",
        help="the config that flies the identification flight, and whose gains and "
        "settings the output keeps (default: x650)",
    )
    parser.add_argument("--out", type=Path, help="write the identified config here (YAML)")
    parser.add_argument(
        "--channels",
        default=",".join(CHANNEL_NAMES),
        help="comma-separated channels to excite and fit: x, y, yaw, z (default: all)",
    )
    parser.add_argument(
        "--min-vaf",
        type=float,
        default=None,
        metavar="PERCENT",
        help="refuse a channel whose held-out VAF is below this (default 60)",
    )
    flight = parser.add_argument_group("the identification flight (without --log)")
    add_link_options(parser, verb="identify", builtin_mock=True)
    flight.add_argument(
        "--arm", action="store_true", help="allow arming a vehicle that is not the built-in mock"
    )
    flight.add_argument(
        "--set-params",
        action="store_true",
        help="set the parameters mavdq needs where they are not as it needs them (as fly)",
    )
    flight.add_argument(
        "--log-dir",
        type=Path,
        default=Path("flights"),
        help="folder for the flight's log (default: flights/)",
    )
    add_mock_options(flight)
    flight.add_argument("--quiet", action="store_true", help="no status lines or progress")
    parser.set_defaults(handler=run, flight_only=_flight_only(parser))


FIT_OPTIONS = frozenset({"log", "config", "out", "channels", "min_vaf", "autopilot", "quiet"})
"""what applies to a flight read with --log too (``--autopilot``: whose thrust it was)"""


def _flight_only(parser: argparse.ArgumentParser) -> dict[str, tuple[str, object]]:
    """dest -> (option, default) of every option that only the flight reads."""
    return {
        action.dest: (action.option_strings[-1], action.default)
        for action in parser._actions
        if action.option_strings and action.dest not in FIT_OPTIONS | {"help"}
    }


def parse_channels(text: str) -> tuple[ChannelName, ...]:
    names = tuple(part.strip() for part in text.split(",") if part.strip())
    wrong = [n for n in names if n not in CHANNEL_NAMES]
    if wrong or not names:
        raise UserError(f"--channels {text!r}: expected a comma-separated list of x, y, yaw, z")
    return tuple(n for n in CHANNEL_NAMES if n in names)


def run(args: argparse.Namespace) -> int:
    from dataclasses import replace

    from mavdq.config import load_controller_config
    from mavdq.config.loader import resolve_path
    from mavdq.identify.data import identify_flight, load_flight
    from mavdq.identify.fit import FitOptions

    channels = parse_channels(args.channels)
    if args.out is not None:
        check_out_file(args.out)
    if args.min_vaf is not None and not 0.0 <= args.min_vaf <= 100.0:
        raise UserError(f"--min-vaf {args.min_vaf:g}: expected a percentage, 0 to 100")
    options = FitOptions() if args.min_vaf is None else FitOptions(min_vaf_percent=args.min_vaf)
    base = resolve_path(args.config)
    base_config = load_controller_config(base)
    if base_config.input != "rate":
        raise UserError(f"--config {args.config}: identify fits rate-level models (input: rate)")
    excited: ExcitedController | None = None
    if args.log is not None:
        given = [flag for dest, (flag, default) in args.flight_only.items()
                 if getattr(args, dest) != default]  # fmt: skip
        if given:
            raise UserError(
                f"--log reads a flight already flown: drop {', '.join(given)} (or --log)"
            )
        folder = Path(args.log)
    else:
        folder, excited = _fly_identification(args, base, channels)
    series = load_flight(folder)
    if args.log is not None and args.autopilot is not None:
        # whose thrust it was, where the folder does not say (a CSV without report.json)
        series = replace(series, thrust_boosted=args.autopilot == "ardupilot")
    if not (series["sp_thrust"] == series["sp_thrust"]).any():
        raise UserError(f"{series.source}: no rate-level setpoints (a torque-level flight?)")
    fits = identify_flight(series, channels, options)
    if excited is None and folder.is_file():  # its flight.csv or a .tlog: its folder's record
        folder = folder.parent
    record = _excitation_record(excited) if excited is not None else _recorded_excitation(folder)
    if record is not None:
        fits = _unfinished_refused(fits, record)
    return _report_and_write(fits, args, base, series.source)


def _fly_identification(
    args: argparse.Namespace, base: Path, channels: tuple[ChannelName, ...]
) -> tuple[Path, ExcitedController]:
    """The identification flight the options ask for: its log folder, and the controller
    that excited it (what it finished, whether a limit cut it short)."""
    from mavdq.cli.common import ConsoleUi
    from mavdq.link.connection import parse_connection

    check_system_ids(args)
    link = link_choice(args)
    builtin = args.connect is None
    ui = ConsoleUi(args.quiet)
    log_dir, excited, failsafes = identification_flight(
        base,
        channels,
        link,
        args.log_dir,
        ui,
        arm_allowed=builtin or args.arm,
        set_params=args.set_params,
        forced_autopilot=None if builtin else args.autopilot,
        connection=None if builtin else parse_connection(args.connect, args.baud),
    )
    for failsafe in failsafes:
        print(f"mavdq: identify: failsafe in the flight: {failsafe}", file=sys.stderr)
    print(f"flight log: {log_dir}")
    return log_dir, excited


def identification_flight(
    base: Path,
    channels: tuple[ChannelName, ...],
    link: LinkChoice,
    log_root: Path,
    ui: ConsoleUi | None = None,
    *,
    arm_allowed: bool,
    set_params: bool = False,
    forced_autopilot: str | None = None,
    connection: ConnectionSpec | None = None,
) -> tuple[Path, ExcitedController, list[str]]:
    """Fly ``base``'s excitation through ``fly``'s own sequence, recorded into a new folder
    under ``log_root``: that folder, the exciting controller, the flight's failsafes."""

    from mavdq.config import load_controller_config
    from mavdq.identify.excited import ExcitedController, excitation_mission
    from mavdq.service.flight import FlightPlan
    from mavdq.service.runner import check_link, fly, held_signals, write_report

    config = load_controller_config(base)
    settings = config.excitation
    if settings is None:
        raise UserError(
            f"{base}: no excitation: section for the identification flight (copy "
            "configs/x650.yaml's), or fit a flight already flown with --log"
        )
    mission, schedule = excitation_mission(settings, channels, str(base))
    made: list[ExcitedController] = []

    def wrap(inner: Controller, clock: Callable[[], float]) -> Controller:
        assert settings is not None
        controller = ExcitedController(inner, schedule, settings.limits, config, clock)
        made.append(controller)
        return controller

    log_dir = new_flight_folder(log_root, "identify")
    plan = FlightPlan(
        mission=mission,
        mission_path="(identification flight)",
        config=config,
        config_path=str(base),
        log_dir=log_dir,
        arm_allowed=arm_allowed,
        set_params=set_params,
        forced_autopilot=forced_autopilot,
        builtin_mock=link.url is None,
        connection=connection,
        controller_wrapper=wrap,
    )
    check_link(plan, link)
    shown = ExcitationUi(ui, made)
    with held_signals():  # a Ctrl-C once the flight has flown waits for its report
        try:
            outcome = fly(plan, link, shown)
        finally:
            shown.end_progress()
        if not made or not (outcome.log_dir / "flight.csv").is_file():
            raise UserError("the identification flight did not fly (no flight log)")
        # what ran to its end: `identify --log` on this folder refuses what the live run does
        outcome.report[EXCITATION_KEY] = _excitation_record(made[0])
        try:
            write_report(outcome, None)  # report.json beside the log, as fly writes it
        except OSError as exc:
            raise UserError(f"cannot write the report: {exc.filename}: {exc.strerror}") from None
    return outcome.log_dir, made[0], list(outcome.report["failsafes"])


class ExcitationUi:
    """The console of ``fly``, plus a status line each time the excitation moves on to
    another channel or kind (which channel, for how long, how much is left in all), so
    that the progress shows on a terminal and in a piped log alike."""

    def __init__(self, inner: ConsoleUi | None, controllers: list[ExcitedController]) -> None:
        from mavdq.service.flight import SilentUi

        self.inner: ConsoleUi | SilentUi = inner if inner is not None else SilentUi()
        self._console = inner
        self._controllers = controllers
        self._shown = ""

    def status(self, text: str) -> None:
        self.inner.status(text)

    def progress(
        self,
        mission_t: float,
        duration: float,
        phase: str,
        errors: tuple[float, float, float, float],
    ) -> None:
        if self._controllers:
            line = self._controllers[0].progress()
            head = line.split(",")[0]
            if head != self._shown and not head.startswith("excitation: resting"):
                self._shown = head
                self.inner.status(line)
        self.inner.progress(mission_t, duration, phase, errors)

    def end_progress(self) -> None:
        if self._console is not None:
            self._console.end_progress()


EXCITATION_KEY = "excitation"
"""report.json's record of an identification flight's excitation: ``completed``, the
(channel, kind) segments that ran to their end, and ``aborted``, why it ended early"""


def _excitation_record(excited: ExcitedController) -> dict[str, Any]:
    return {
        "completed": sorted([channel, kind] for channel, kind in excited.completed),
        "aborted": excited.aborted,
    }


def _recorded_excitation(folder: Path) -> dict[str, Any] | None:
    """The record an identification flight left in its report.json (None: another
    flight, or no report beside the log: nothing to refuse on)."""
    import json

    try:
        report = json.loads((folder / "report.json").read_text(encoding="utf-8"))
    except (OSError, ValueError):
        return None
    record = report.get(EXCITATION_KEY) if isinstance(report, dict) else None
    return record if isinstance(record, dict) else None


def _unfinished_refused(
    fits: dict[str, ChannelFit], record: dict[str, Any]
) -> dict[str, ChannelFit]:
    """A channel whose doublets or multisine did not run to their end (a limit cut them
    short, or the flight ended first: Ctrl-C, a failsafe) is refused, saying so: its data
    are not the excitation the fit is meant to see. ``record``: :func:`_excitation_record`,
    from the live run or from its report.json."""
    from dataclasses import replace

    aborted = record.get("aborted")
    why = (
        f"excitation aborted ({aborted})"
        if aborted is not None
        else "the flight ended before this channel's excitation did"
    )
    completed = {tuple(entry) for entry in record.get("completed", ())}
    out = dict(fits)
    for name, fit in fits.items():
        channel = name.removesuffix("-b1")
        done = {kind for ch, kind in completed if ch == channel}
        if done != {"doublets", "multisine"}:
            out[name] = replace(fit, refusal=why)
    return out


def _report_and_write(
    fits: dict[str, ChannelFit], args: argparse.Namespace, base: Path, source: str
) -> int:
    import re

    from mavdq.config import load_controller_config
    from mavdq.identify.output import config_text, header, model_values

    for fit in fits.values():
        print(fit.summary())
    refused = [f for name, f in fits.items() if not f.accepted and not name.endswith("-b1")]
    for fit in refused:
        print(f"mavdq: identify: {fit.channel}: {fit.refusal}", file=sys.stderr)
    if refused:
        return 1
    for name, fit in fits.items():
        if name.endswith("-b1") and not fit.accepted:
            print(f"mavdq: identify: {fit.channel}: {fit.refusal}; keeping the config's b1",
                  file=sys.stderr)  # fmt: skip
    if args.out is not None:
        text = config_text(base, model_values(fits), header(fits, source, base), args.out)
        text = re.sub(r"^name: .*$", f"name: {args.out.stem}", text, count=1, flags=re.MULTILINE)
        # Beside the target (relative paths resolve alike), checked, then moved into
        # place: a config that fails (A_iH no longer Hurwitz with the kept gains) is
        # never left behind.
        staged = args.out.with_name(f".{args.out.name}.partial")
        try:
            args.out.parent.mkdir(parents=True, exist_ok=True)
            staged.write_text(text, encoding="utf-8")
        except OSError as exc:  # it could be made when the flight began (check_out_file)
            staged.unlink(missing_ok=True)
            raise UserError(f"--out {args.out}: cannot write it: {exc.strerror}") from None
        try:
            load_controller_config(staged)
        except BaseException:
            staged.unlink(missing_ok=True)
            raise
        move_into_place(staged, args.out)
        print(f"wrote {args.out}")
    return 0
