"""``mavdq relay``: a loopback UDP relay with seeded loss, duplication and reordering
between an autopilot and mavdq (the relay itself: mavdq.sim.faults.FaultRelay)."""

from __future__ import annotations

import argparse
import math
import sys
from typing import TYPE_CHECKING

from mavdq.cli.common import check_seed, stop_on_signals
from mavdq.errors import UserError

if TYPE_CHECKING:
    from mavdq.cli.common import Subparsers
    from mavdq.sim.faults import FaultProfile


def register(subparsers: Subparsers) -> None:
    parser = subparsers.add_parser(
        "relay",
        help="a loopback UDP relay that loses, duplicates and reorders packets (seeded)",
        description="Loopback UDP relay with packet loss, duplication and reordering: point "
        "the autopilot (mavdq sim --listen udpout:127.0.0.1:A) at --autopilot-port and "
        "mavdq (--connect udpout:127.0.0.1:B) at --client-port. Each side's peer is whoever "
        "last sent to it. Stops on Ctrl-C or SIGTERM, exit 0.",
    )
    parser.add_argument("--autopilot-port", type=int, required=True, metavar="A")
    parser.add_argument("--client-port", type=int, required=True, metavar="B")
    parser.add_argument("--loss", type=float, default=0.0, help="probability, both ways")
    parser.add_argument("--duplicate", type=float, default=0.0, help="probability, both ways")
    parser.add_argument("--reorder", type=float, default=0.0, help="probability, both ways")
    parser.add_argument("--seed", type=int, default=0, help="seed of the fault draws")
    parser.set_defaults(handler=run)


def _check(args: argparse.Namespace) -> None:
    for option in ("autopilot_port", "client_port"):
        port = getattr(args, option)
        if not 0 <= port <= 65535:
            raise UserError(f"--{option.replace('_', '-')} {port}: expected 0..65535")
    for option in ("loss", "duplicate", "reorder"):
        value = getattr(args, option)
        if not (math.isfinite(value) and 0.0 <= value <= 1.0):
            raise UserError(f"--{option} {value:g}: expected a probability in [0, 1]")
    check_seed(args.seed)


def run(args: argparse.Namespace) -> int:
    import asyncio

    from mavdq.sim.faults import FaultProfile

    _check(args)
    profile = FaultProfile(loss=args.loss, duplicate=args.duplicate, reorder=args.reorder)
    asyncio.run(_serve(args, profile))
    return 0


async def _serve(args: argparse.Namespace, profile: FaultProfile) -> None:
    from mavdq.sim.faults import FaultRelay

    stop = stop_on_signals()
    relay = FaultRelay(
        autopilot_port=args.autopilot_port,
        client_port=args.client_port,
        seed=args.seed,
        monitor=False,
    )
    try:
        await relay.start()
    except OSError as exc:
        relay.close()
        raise UserError(f"cannot open the relay's ports: {exc.strerror}") from None
    relay.set_profile(profile)
    print(
        f"mavdq relay: autopilot side udp 127.0.0.1:{relay.autopilot_port}, client side udp "
        f"127.0.0.1:{relay.client_port} ({profile})",
        flush=True,
    )
    try:
        await stop.wait()
    finally:
        relay.close()
    counts = "; ".join(
        f"{direction}: {s.received} received, {s.lost} lost, {s.duplicated} duplicated, "
        f"{s.reordered} reordered"
        for direction, s in relay.model.stats.items()
    )
    print(f"mavdq relay: stopped ({counts})", file=sys.stderr, flush=True)
