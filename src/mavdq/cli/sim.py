"""``mavdq sim``: run the mock autopilot as a process, in real time, on a MAVLink socket."""

from __future__ import annotations

import argparse
import math
import sys
import time
from typing import TYPE_CHECKING

from mavdq.cli.common import AUTOPILOTS, add_signing_key, check_seed, stop_on_signals
from mavdq.errors import UserError

if TYPE_CHECKING:
    from mavdq.cli.common import Subparsers
    from mavdq.sim.server import SimServer

PLANT_CONFIG = "configs/mock-x650.yaml"
"""the plant's default, as mavdq.sim.autopilot.DEFAULT_PLANT_CONFIG_PATH (a test holds them
equal): named here so --help does not import the simulator"""
AUTOPILOT_CONFIG = "configs/mock-autopilot.yaml"
"""as mavdq.sim.autopilot.config.DEFAULT_CONFIG_PATH"""
_NAMES = {"px4": "PX4", "ardupilot": "ArduPilot Copter"}


def register(subparsers: Subparsers) -> None:
    parser = subparsers.add_parser(
        "sim",
        help="run the built-in mock autopilot (PX4 or ArduPilot) on a MAVLink socket",
        description=(
            "Run the mock autopilot in real time. PX4 sends to udp 127.0.0.1:14540 as "
            "PX4 SITL does; ArduPilot listens on tcp 127.0.0.1:5760 as its SITL does."
        ),
    )
    parser.add_argument("--autopilot", choices=AUTOPILOTS, default="px4")
    parser.add_argument(
        "--listen",
        metavar="URL",
        help="udpout:HOST:PORT, udpin:HOST:PORT, tcp:HOST:PORT, pty (a pseudo-terminal: "
        "its path is printed; mavdq fly --connect PATH --baud N) or serial:DEVICE:BAUD "
        "(default: udpout:127.0.0.1:14540 for px4, tcp:127.0.0.1:5760 for ardupilot)",
    )
    parser.add_argument("--scenario", default="default", help="scenario name in the plant config")
    parser.add_argument(
        "--config",
        default=PLANT_CONFIG,
        metavar="FILE",
        help=f"plant and scenarios, a file or a shipped name (default {PLANT_CONFIG})",
    )
    parser.add_argument(
        "--autopilot-config",
        default=AUTOPILOT_CONFIG,
        metavar="FILE",
        help=f"autopilot behaviour, streams, parameters (default {AUTOPILOT_CONFIG})",
    )
    parser.add_argument("--seed", type=int, default=0, help="seed of disturbances and noise")
    parser.add_argument(
        "--speed", type=float, default=1.0, help="simulated seconds per wall second (default 1)"
    )
    parser.add_argument(
        "--local-port",
        type=int,
        default=0,
        metavar="N",
        help="local UDP port for udpout (default: ephemeral)",
    )
    add_signing_key(
        parser,
        help="MAVLink 2 signing: sign everything, reject unsigned or wrongly signed input; "
        "FILE holds 32 raw bytes, 64 hex digits or a passphrase (SHA-256, as MAVProxy)",
    )
    parser.set_defaults(handler=run)


def run(args: argparse.Namespace) -> int:
    """Exit code 0 after Ctrl-C or SIGTERM; UserError for bad input."""
    import asyncio

    from mavdq.config.loader import read_yaml_mapping, resolve_path
    from mavdq.sim.autopilot import SigningSetup, build_autopilot
    from mavdq.sim.server import DEFAULT_URLS, SimServer, parse_listen_address

    if not (args.speed > 0.0 and math.isfinite(args.speed)):
        raise UserError(f"--speed {args.speed}: expected a positive factor (1 = real time)")
    if not 0 <= args.local_port <= 65535:
        raise UserError(f"--local-port {args.local_port}: expected 0..65535")
    check_seed(args.seed)
    plant_config = resolve_path(args.config)
    autopilot_config = resolve_path(args.autopilot_config)
    read_yaml_mapping(plant_config)  # missing, binary or broken files: one line each
    endpoint = parse_listen_address(args.listen or DEFAULT_URLS[args.autopilot])
    if args.local_port and endpoint.kind != "udpout":
        raise UserError(
            f"--local-port is for a udpout link, not {endpoint}: a {endpoint.kind} link's "
            "own port is in --listen"
        )
    signing = None
    if args.signing_key is not None:
        from mavdq.link.signing import load_secret, signing_timestamp

        signing = SigningSetup(
            load_secret(args.signing_key),
            initial_timestamp=signing_timestamp(),
            wall_clock=time.time,
        )
    autopilot = build_autopilot(
        args.autopilot,
        scenario=args.scenario,
        seed=args.seed,
        plant_config=plant_config,
        autopilot_config=autopilot_config,
        signing=signing,
    )
    server = SimServer(autopilot, endpoint, speed=args.speed, local_port=args.local_port)
    return asyncio.run(_serve(server, args))


async def _serve(server: SimServer, args: argparse.Namespace) -> int:
    import asyncio

    stop = stop_on_signals()
    await server.start()
    speed = "" if args.speed == 1.0 else f", {args.speed:g}x real time"
    if args.signing_key is not None:
        speed += ", signed"
    print(
        f"mavdq sim: {_NAMES[args.autopilot]} mock (scenario {args.scenario}, seed {args.seed}"
        f"{speed}) {server.describe()}",
        flush=True,
    )
    stopped = asyncio.create_task(stop.wait())
    runner = asyncio.create_task(server.wait())
    await asyncio.wait({stopped, runner}, return_when=asyncio.FIRST_COMPLETED)
    stopped.cancel()
    await server.stop()  # re-raises if the simulation itself failed
    codec = server.runner.autopilot.codec
    signed = (
        f" (signing rejected {codec.unsigned_rejected} unsigned and {codec.bad_signatures} "
        "wrongly signed messages)"
        if codec.signed
        else ""
    )
    print(f"mavdq sim: stopped{signed}", file=sys.stderr, flush=True)
    return 0
