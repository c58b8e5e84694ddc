"""``mavdq identify --log FLIGHT_DIR [--out CONFIG]``: the rate-level channel models of
DESIGN §2 fitted from a flown flight's folder (flight.csv, or its flight.tlog alone), and a
complete config with the fitted model numbers (the input config's gains kept).

Exit 0 every requested channel fitted; 1 a channel refused (input never moved, too little
excitation, VAF below the threshold: one line each), no config written; 2 bad input (no
such folder, no log in it, a truncated or foreign log)."""

from __future__ import annotations

import argparse
import sys
from pathlib import Path
from typing import TYPE_CHECKING

from mavdq.errors import UserError

if TYPE_CHECKING:
    from mavdq.cli.common import Subparsers

CHANNEL_NAMES = ("x", "y", "yaw", "z")


def register(subparsers: Subparsers) -> None:
    parser = subparsers.add_parser(
        "identify",
        help="fit the channel models (rate-loop τ and delay, b1, b_z, hover thrust) from a flight",
        description="Fit DESIGN §2's rate-level channel models from a flight folder written by "
        "`mavdq fly` (flight.csv, or flight.tlog): per channel the parameters, 95 % intervals, "
        "the delay, and the VAF on the held-out last 30 %; write a config with them.",
    )
    parser.add_argument("--log", required=True, metavar="FLIGHT_DIR", help="a flight folder")
    parser.add_argument(
        "--config",
        default="x650",
        help="the config whose gains and settings the output keeps (default: x650)",
    )
    parser.add_argument("--out", type=Path, help="write the identified config here (YAML)")
    parser.add_argument(
        "--channels",
        default=",".join(CHANNEL_NAMES),
        help="comma-separated channels to fit: x, y, yaw, z (default: all)",
    )
    parser.add_argument(
        "--min-vaf",
        type=float,
        default=None,
        metavar="PERCENT",
        help="refuse a channel whose held-out VAF is below this (default 60)",
    )
    parser.set_defaults(handler=run)


def parse_channels(text: str) -> tuple[str, ...]:
    names = tuple(part.strip() for part in text.split(",") if part.strip())
    wrong = [n for n in names if n not in CHANNEL_NAMES]
    if wrong or not names:
        raise UserError(f"--channels {text!r}: expected a comma-separated list of x, y, yaw, z")
    return names


def run(args: argparse.Namespace) -> int:
    import os
    import re

    from mavdq.config import load_controller_config
    from mavdq.config.loader import resolve_path
    from mavdq.identify.data import identify_flight, load_flight
    from mavdq.identify.fit import FitOptions
    from mavdq.identify.output import config_text, header, model_values

    channels = parse_channels(args.channels)
    options = FitOptions() if args.min_vaf is None else FitOptions(min_vaf_percent=args.min_vaf)
    base = resolve_path(args.config)
    base_config = load_controller_config(base)
    if base_config.input != "rate":
        raise UserError(f"--config {args.config}: identify fits rate-level models (input: rate)")
    series = load_flight(Path(args.log))
    if not (series["sp_thrust"] == series["sp_thrust"]).any():
        raise UserError(f"{series.source}: no rate-level setpoints (a torque-level flight?)")
    fits = identify_flight(series, channels, options)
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
        text = config_text(base, model_values(fits), header(fits, series.source, base))
        text = re.sub(r"^name: .*$", f"name: {args.out.stem}", text, count=1, flags=re.MULTILINE)
        args.out.parent.mkdir(parents=True, exist_ok=True)
        # Beside the target (relative paths resolve alike), checked, then moved into
        # place: a config that fails (A_iH no longer Hurwitz with the kept gains) is
        # never left behind.
        staged = args.out.with_name(f".{args.out.name}.partial")
        staged.write_text(text, encoding="utf-8")
        try:
            load_controller_config(staged)
        except BaseException:
            staged.unlink(missing_ok=True)
            raise
        os.replace(staged, args.out)
        print(f"wrote {args.out}")
    return 0
