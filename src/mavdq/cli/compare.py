"""``mavdq compare MISSION...``: fly every mission × controller × scenario × seed in
lockstep on the built-in mock, and compare the controllers in tables.

The campaign runs on every local core (``--workers``) or on a Dask cluster
(``--cluster``), and is written to ``--out DIR`` as ``campaign.csv`` and
``campaign.json`` (one row per flight); ``--from DIR`` prints the tables of a campaign
already flown. Exit codes: 0 every flight flew (whether or not it met its criteria),
1 some flight failed to fly (its row says why), 2 bad input.
"""

from __future__ import annotations

import argparse
import contextlib
import sys
from datetime import UTC, datetime
from pathlib import Path
from typing import TYPE_CHECKING

from mavdq.cli.common import AUTOPILOTS
from mavdq.control.names import CONTROLLER_NAMES
from mavdq.errors import UserError

if TYPE_CHECKING:
    from mavdq.campaign.files import Campaign
    from mavdq.campaign.plan import CampaignPlan
    from mavdq.campaign.pool import StopRequest
    from mavdq.campaign.run import Row
    from mavdq.cli.common import Subparsers

DEFAULT_SEEDS = 20
DEFAULT_SCENARIOS = "default"


def register(subparsers: Subparsers) -> None:
    parser = subparsers.add_parser(
        "compare",
        help="fly a campaign of missions x controllers x scenarios x seeds and compare",
        description="Fly every combination of the missions, controllers, scenarios and seeds "
        "in lockstep on the built-in mock (on every local core, or a Dask cluster), write "
        "the campaign to --out as CSV and JSON, and print per mission and scenario the "
        "errors of each controller against the truth: RMS and steady-state max, mean and "
        "95th percentile over the seeds.",
    )
    parser.add_argument(
        "missions",
        nargs="*",
        metavar="MISSION",
        help="mission files or shipped names, e.g. hover step_x missions/circle.yaml",
    )
    parser.add_argument(
        "--controllers",
        metavar="A,B",
        help="registered controllers, comma-separated (default: all of them: "
        f"{', '.join(CONTROLLER_NAMES)})",
    )
    parser.add_argument(
        "--scenarios",
        metavar="A,B",
        default=None,
        help="built-in mock scenarios of configs/mock-x650.yaml, comma-separated "
        f"(default: {DEFAULT_SCENARIOS})",
    )
    parser.add_argument(
        "--seeds",
        type=int,
        default=None,
        metavar="N",
        help=f"fly seeds 0..N-1 of each combination (default: {DEFAULT_SEEDS})",
    )
    parser.add_argument(
        "--config",
        help="controller config for every mission (default: the one each mission names)",
    )
    parser.add_argument("--autopilot", choices=AUTOPILOTS, help="the mock's flavour (default px4)")
    parser.add_argument(
        "--out",
        type=Path,
        metavar="DIR",
        help="where campaign.csv and campaign.json go (default: campaigns/<time>-compare)",
    )
    parser.add_argument(
        "--workers",
        type=int,
        metavar="N",
        help="local processes (default: every core this process may use)",
    )
    parser.add_argument(
        "--cluster",
        metavar="tcp://HOST:8786",
        help="fly on this Dask distributed scheduler instead (pip install 'mavdq[cluster]')",
    )
    parser.add_argument(
        "--logs",
        action="store_true",
        help="keep each flight's folder (flight.csv, flight.tlog, report.json) under "
        "DIR/flights/ (default: only the campaign files; on a cluster, the workers' disk)",
    )
    parser.add_argument(
        "--from",
        dest="from_dir",
        type=Path,
        metavar="DIR",
        help="print the tables of the campaign in DIR without flying",
    )
    parser.add_argument(
        "--errors",
        choices=("true", "estimate"),
        default="true",
        help="which errors the tables show: against the truth (default) or the estimate",
    )
    parser.add_argument("--quiet", action="store_true", help="no progress bar")
    parser.set_defaults(handler=run)


def _names(text: str | None, option: str) -> tuple[str, ...]:
    if text is None:
        return ()
    names = tuple(dict.fromkeys(part.strip() for part in text.split(",") if part.strip()))
    if not names:
        raise UserError(f"{option} {text!r}: expected names separated by commas")
    return names


def _check_known(option: str, names: tuple[str, ...], known: tuple[str, ...]) -> None:
    unknown = [n for n in names if n not in known]
    if unknown:
        raise UserError(
            f"{option}: no {', '.join(map(repr, unknown))}; expected one of {', '.join(known)}"
        )


def build_plan(args: argparse.Namespace) -> CampaignPlan:
    """The campaign the options ask for, every name checked before anything flies."""
    from mavdq.campaign.plan import CampaignPlan, MissionInput
    from mavdq.config import load_controller_config
    from mavdq.config.loader import resolve_path
    from mavdq.control.registry import CONTROLLERS
    from mavdq.mission import load_mission
    from mavdq.mission.loader import mission_config_path
    from mavdq.sim.autopilot import DEFAULT_PLANT_CONFIG_PATH
    from mavdq.sim.physics import load_mock_config

    if not args.missions:
        raise UserError("expected at least one MISSION (or --from DIR)")
    seeds = DEFAULT_SEEDS if args.seeds is None else args.seeds
    if seeds < 1:
        raise UserError(f"--seeds {seeds}: expected a whole number >= 1")
    registered = tuple(CONTROLLERS)
    controllers = _names(args.controllers, "--controllers") or registered
    _check_known("--controllers", controllers, registered)
    given = DEFAULT_SCENARIOS if args.scenarios is None else args.scenarios
    scenarios = _names(given, "--scenarios")
    known = load_mock_config(resolve_path(DEFAULT_PLANT_CONFIG_PATH)).scenario_names
    _check_known("--scenarios", scenarios, known)
    missions: list[MissionInput] = []
    for given in args.missions:
        path = resolve_path(given, kind="missions")
        mission = load_mission(path)
        if any(m.key == mission.name for m in missions):
            raise UserError(f"{given}: a second mission named {mission.name!r} in one campaign")
        config_path = (
            resolve_path(args.config, kind="configs")
            if args.config
            else mission_config_path(path, mission)
        )
        config = load_controller_config(config_path)
        missions.append(MissionInput(mission.name, mission, str(path), config, str(config_path)))
    return CampaignPlan(
        tuple(missions), controllers, scenarios, tuple(range(seeds)), args.autopilot or "px4"
    )


def _check_options(args: argparse.Namespace) -> None:
    if args.from_dir is not None:
        flying = [
            flag
            for flag, given in (
                ("MISSION", bool(args.missions)),
                # what chose the flights: the campaign in DIR was flown with its own
                ("--controllers", args.controllers is not None),
                # (None unless given: a default value given is given too)
                ("--scenarios", args.scenarios is not None),
                ("--seeds", args.seeds is not None),
                ("--config", args.config is not None),
                ("--autopilot", args.autopilot is not None),
                ("--out", args.out is not None),
                ("--workers", args.workers is not None),
                ("--cluster", args.cluster is not None),
                ("--logs", args.logs),
            )
            if given
        ]
        if flying:
            raise UserError(f"--from prints a campaign already flown: drop {', '.join(flying)}")
        return
    if args.workers is not None and args.workers < 1:
        raise UserError(f"--workers {args.workers}: expected a whole number >= 1")
    if args.cluster is not None and not args.cluster.strip():
        raise UserError("--cluster: expected a scheduler's address, e.g. tcp://HOST:8786")
    if args.workers is not None and args.cluster is not None:
        raise UserError("--workers is for the local pool; a --cluster has its own workers")


def _out_dir(args: argparse.Namespace) -> tuple[Path, list[Path]]:
    """The campaign's folder, made and known writable before anything flies, and the
    folders made for it here, deepest first; never one that holds a campaign already (its
    files would be overwritten, by a stopped run's few rows too)."""
    from mavdq.campaign import files
    from mavdq.cli.common import check_creatable

    if args.out is not None:
        out: Path = args.out
        if out.exists() and not out.is_dir():
            raise UserError(f"--out {out}: is a file; expected a folder")
    else:
        stamp = datetime.now(UTC).strftime("%Y%m%d-%H%M%S")
        out = Path("campaigns") / f"{stamp}-compare"
    if files.is_campaign(out):
        raise UserError(
            f"--out {out}: holds a campaign already ({files.CSV_NAME}); "
            "give another folder, or remove that one first"
        )
    made = [folder for folder in (out, *out.parents) if not folder.exists()]
    try:
        out.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise UserError(f"--out {out}: cannot make the folder: {exc.strerror}") from None
    check_creatable("--out", out / files.CSV_NAME)
    return out, made


def fly_campaign(
    args: argparse.Namespace, plan: CampaignPlan, out: Path, stop: StopRequest | None = None
) -> Campaign:
    """Every flight of ``plan``, with a progress bar on stderr; the campaign. ``stop``:
    the signal handler the caller installed (:func:`~mavdq.campaign.pool.run_local`)."""
    import time
    from importlib.metadata import version

    from rich.console import Console
    from rich.progress import (
        BarColumn,
        MofNCompleteColumn,
        Progress,
        TextColumn,
        TimeElapsedColumn,
        TimeRemainingColumn,
    )

    from mavdq.campaign.files import Campaign
    from mavdq.campaign.pool import default_workers, run_cluster, run_local

    specs = plan.flights()
    log_root = str(out / "flights") if args.logs else None
    workers = args.workers or default_workers()
    where = f"on {args.cluster}" if args.cluster else f"on {workers} local workers"
    progress = Progress(
        TextColumn("{task.description}"),
        BarColumn(),
        MofNCompleteColumn(),
        TextColumn("elapsed"),
        TimeElapsedColumn(),
        TextColumn("eta"),
        TimeRemainingColumn(),
        console=Console(stderr=True),
        disable=args.quiet,
    )
    failed = 0

    with progress:
        task = progress.add_task(f"flying {len(specs)} flights {where}", total=len(specs))

        def on_row(_index: int, row: Row) -> None:
            nonlocal failed
            failed += bool(row["error"])
            note = f" ({failed} failed to fly)" if failed else ""
            progress.update(
                task, advance=1, description=f"flying {len(specs)} flights {where}{note}"
            )

        started = datetime.now(UTC).isoformat(timespec="seconds")
        wall0 = time.perf_counter()
        arrived: dict[int, Row] = {}

        def keep(index: int, row: Row) -> None:
            arrived[index] = row
            on_row(index, row)

        try:
            if args.cluster:
                rows = run_cluster(plan, specs, address=args.cluster, log_root=log_root,
                                   on_row=keep, stop=stop)  # fmt: skip
            else:
                rows = run_local(plan, specs, workers=workers, log_root=log_root, on_row=keep,
                                 stop=stop)  # fmt: skip
        except BaseException as exc:
            # Ctrl-C or a worker that died: what was flown is kept, then the cause goes on.
            _keep_partial(out, plan, [arrived[i] for i in sorted(arrived)], len(specs), started)
            if isinstance(exc, Exception) and not isinstance(exc, UserError):
                raise UserError(
                    f"the campaign stopped after {len(arrived)} of {len(specs)} flights: "
                    f"{type(exc).__name__}: {exc} (the flown ones are in {out})"
                ) from None
            raise
        wall = time.perf_counter() - wall0
    flown = sum(float(r["duration_s"]) for r in rows if not r["error"])
    run_info = {
        "mavdq": version("mavdq"),
        "started": started,
        "wall_s": wall,
        "flights": len(rows),
        "flight_s": flown,
        "workers": None if args.cluster else min(workers, len(specs)),
        "cluster": args.cluster,
    }
    return Campaign(rows, plan.describe(), run_info)


def _keep_partial(
    out: Path, plan: CampaignPlan, rows: list[Row], planned: int, started: str
) -> None:
    """Write the rows flown before a campaign stopped (``run.complete`` false)."""
    from importlib.metadata import version

    from mavdq.campaign import files

    if not rows:
        return
    info = {"mavdq": version("mavdq"), "started": started, "flights": len(rows),
            "planned": planned, "complete": False}  # fmt: skip
    with contextlib.suppress(OSError):
        files.write(out, files.Campaign(rows, plan.describe(), info))
        print(f"mavdq: compare: {len(rows)} of {planned} flights kept in {out}", file=sys.stderr)


def run(args: argparse.Namespace) -> int:
    from mavdq.campaign import files
    from mavdq.campaign.pool import StopRequest, handling_signals
    from mavdq.campaign.table import ERROR_SET_NAMES, aggregate, render
    from mavdq.cli.common import table_console

    _check_options(args)
    errors = ERROR_SET_NAMES[args.errors]
    if args.from_dir is not None:
        campaign = files.read(args.from_dir)
        render(aggregate(campaign.rows, errors), table_console(), errors)
        missing = files.incomplete(campaign)
        if missing:
            print(f"mavdq: compare: {args.from_dir}: {missing}", file=sys.stderr)
        return 1 if any(row["error"] for row in campaign.rows) else 0
    plan = build_plan(args)
    # A signal from here to the end of the flights stops the campaign as Ctrl-C does, from
    # before its folder is made (one stopped while it starts leaves nothing behind), and
    # raises nowhere but at StopRequest.check: mavdq.campaign.pool.
    stop = StopRequest()
    with handling_signals(stop):
        out, made = _out_dir(args)
        try:
            stop.check()
            campaign = fly_campaign(args, plan, out, stop)
        except BaseException:
            with contextlib.suppress(OSError):  # only while empty: no flight was kept
                for folder in made:
                    folder.rmdir()
            raise
    try:
        csv_path, json_path = files.write(out, campaign)
    except OSError as exc:
        raise UserError(f"--out {out}: cannot write the campaign: {exc.strerror}") from None
    console = table_console()
    render(aggregate(campaign.rows, errors), console, errors)
    info = campaign.run
    console.print(
        f"{info['flights']} flights, {info['flight_s']:.0f} s flown in {info['wall_s']:.1f} s "
        f"({info['flight_s'] / max(info['wall_s'], 1e-9):.0f}x real time): "
        f"{csv_path}, {json_path}",
        highlight=False,
    )
    return 1 if any(row["error"] for row in campaign.rows) else 0
