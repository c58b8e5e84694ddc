"""``mavdq preflight --connect URL``: a go / no-go table before flying a real autopilot.

Exit codes: 0 every check is go (a warning is a go), 1 at least one no-go, 2 bad input or
could not connect.
"""

from __future__ import annotations

import argparse
import math
from typing import TYPE_CHECKING, Any

from mavdq.cli.common import ConsoleUi, add_link_options, check_system_ids, table_console
from mavdq.errors import UserError

if TYPE_CHECKING:
    from mavdq.cli.common import Subparsers
    from mavdq.config import ControllerConfig
    from mavdq.link.codec import SigningKey
    from mavdq.link.connection import ConnectionSpec
    from mavdq.preflight import CheckResult, PreflightSettings

DEFAULT_CONFIG = "configs/x650.yaml"
SETTINGS = "configs/preflight.yaml"
"""as mavdq.preflight.settings.DEFAULT_SETTINGS_PATH (a test holds them equal)"""


def register(subparsers: Subparsers) -> None:
    parser = subparsers.add_parser(
        "preflight",
        help="go / no-go checks of an autopilot before flying it (firmware, params, rates)",
        description="Connect, identify the autopilot and its firmware, check the parameters "
        "mavdq depends on, wait for the estimator and pre-arm checks, and measure the "
        "telemetry rates at the config's loop rate. Prints a table of GO, WARN (a go with a "
        "caveat, e.g. PX4 with RC connected and COM_RCL_EXCEPT bit 2 clear: RC loss ends "
        "OFFBOARD) and NO-GO rows, with the fix for each no-go and the advice for each "
        "warning. Every message it asks for is asked again until it arrives (lossy links). "
        "It never sets a parameter: 'mavdq fly --set-params' sets what mavdq needs, "
        "'--set-param NAME=VALUE' anything else. "
        "Exit 0 all go (warnings included), 1 any no-go, 2 bad input or no connection.",
    )
    add_link_options(parser, verb="check", builtin_mock=False)
    parser.add_argument(
        "--config",
        default=DEFAULT_CONFIG,
        help="controller config, a file or a shipped name: loop rate, failsafe and link "
        f"timeouts (default {DEFAULT_CONFIG})",
    )
    parser.add_argument(
        "--preflight-config",
        default=SETTINGS,
        metavar="FILE",
        help=f"what 'go' means: windows, thresholds (default {SETTINGS})",
    )
    parser.add_argument(
        "--wait",
        type=float,
        metavar="S",
        help="wait up to S seconds for the estimator and pre-arm checks "
        "(default: estimator_wait_s of the preflight config; ArduPilot SITL needs ~40 s "
        "after boot)",
    )
    parser.add_argument(
        "--measure",
        type=float,
        metavar="S",
        help="measure telemetry rates over S seconds (default: measure_s of the preflight config)",
    )
    parser.add_argument("--json", action="store_true", help="print JSON instead of a table")
    parser.set_defaults(handler=run)


def _seconds(option: str, value: float | None, *, positive: bool) -> None:
    if value is None:
        return
    if not math.isfinite(value) or value < 0 or (positive and value == 0):
        expected = "a positive" if positive else "a non-negative"
        raise UserError(f"{option} {value:g}: expected {expected} number of seconds")


def run(args: argparse.Namespace) -> int:
    import asyncio
    import json

    from mavdq.config import load_controller_config
    from mavdq.config.loader import resolve_path
    from mavdq.link import parse_connection
    from mavdq.link.codec import SigningKey
    from mavdq.link.signing import load_secret
    from mavdq.preflight import all_go, load_preflight_settings, warnings

    _seconds("--wait", args.wait, positive=False)
    _seconds("--measure", args.measure, positive=True)
    check_system_ids(args)
    config = load_controller_config(resolve_path(args.config))
    settings = load_preflight_settings(resolve_path(args.preflight_config))
    spec = parse_connection(args.connect, args.baud)
    signing = SigningKey(load_secret(args.signing_key)) if args.signing_key is not None else None
    results, summary = asyncio.run(_check(args, config, settings, spec, signing))
    if args.json:
        warned = [r.name for r in warnings(results)]
        checks = [r.to_json() for r in results]
        print(json.dumps({**summary, "go": all_go(results), "warnings": warned, "checks": checks}))
    else:
        _print_table(args.connect, results)
    return 0 if all_go(results) else 1


async def _check(
    args: argparse.Namespace,
    config: ControllerConfig,
    settings: PreflightSettings,
    spec: ConnectionSpec,
    signing: SigningKey | None,
) -> tuple[list[CheckResult], dict[str, Any]]:
    from mavdq.link import connect, profile_for
    from mavdq.link.codec import MavlinkCodec
    from mavdq.preflight import run_checks

    status = ConsoleUi(quiet=args.json).status  # JSON mode: no progress lines
    status(f"connecting to {args.connect}")
    endpoint = await connect(
        args.connect,
        config.link,
        baud=args.baud,
        sysid=args.sysid,
        codec=MavlinkCodec(
            *config.link.source_ids(args.source_system, args.source_component), signing=signing
        ),
    )
    try:
        target = await endpoint.wait_target()  # (its error names a signing mismatch)
        profile = profile_for(target.autopilot, config.link, args.autopilot)
        status(f"system {target.system}: {profile.name} profile")
        results = await run_checks(
            endpoint,
            profile,
            config,
            measure_s=args.measure if args.measure is not None else settings.measure_s,
            settings=settings,
            link=spec,
            estimator_wait_s=args.wait,
            progress=status,
            signing=signing is not None,
        )
    finally:
        await endpoint.close()
    summary = {
        "connect": args.connect,
        "system": target.system,
        "profile": profile.name,
        "loop_rate_hz": config.loop_rate_hz,
        "signed": signing is not None,
    }
    return results, summary


def _print_table(url: str, results: list[CheckResult]) -> None:
    from rich.table import Table

    console = table_console()
    table = Table(title=f"mavdq preflight: {url}", show_lines=True)
    table.add_column("check", no_wrap=True)
    table.add_column("", no_wrap=True)
    table.add_column("detail", ratio=3)
    table.add_column("fix", ratio=3)
    for r in results:
        fix = r.fix if r.verdict != "GO" else ""
        table.add_row(r.name, _VERDICT_STYLE[r.verdict], r.detail, fix)
    console.print(table, highlight=False)
    failed = [r.name for r in results if not r.ok]
    warned = [r.name for r in results if r.warning]
    with_warnings = f" ({len(warned)} with a warning: {', '.join(warned)})" if warned else ""
    if failed:
        console.print(
            f"[bold red]NO-GO[/bold red]: {len(failed)} of {len(results)} checks fail "
            f"({', '.join(failed)})",
            highlight=False,
        )
        if warned:
            console.print(f"[yellow]WARN[/yellow]: {', '.join(warned)}", highlight=False)
    else:
        console.print(
            f"[green]GO[/green]: all {len(results)} checks pass{with_warnings}", highlight=False
        )


_VERDICT_STYLE = {
    "GO": "[green]GO[/green]",
    "WARN": "[bold yellow]WARN[/bold yellow]",
    "NO-GO": "[bold red]NO-GO[/bold red]",
}
