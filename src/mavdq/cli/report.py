"""``mavdq report DIR``: figures of a flight or of a campaign, as PNG files.

DIR is a flight's log folder as ``mavdq fly`` writes it (``flight.csv``, and
``report.json`` for the metrics and criteria): positions against references, the path
of a circle, Euler angles and each channel's ``u``, ``u_N``, ``u_R``. Or a campaign
folder of ``mavdq compare --out`` (``campaign.json`` / ``campaign.csv``): box plots per
controller and scenario. Exit codes: 0 written, 2 bad input.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path
from typing import TYPE_CHECKING

from mavdq.errors import UserError

if TYPE_CHECKING:
    from mavdq.cli.common import Subparsers


def register(subparsers: Subparsers) -> None:
    parser = subparsers.add_parser(
        "report",
        help="draw a flight's or a campaign's figures (PNG)",
        description="Draw the figures of a flight log folder (mavdq fly) or of a campaign "
        "folder (mavdq compare --out) as PNG files. Needs matplotlib: "
        "pip install 'mavdq[plot]'.",
    )
    parser.add_argument("folder", type=Path, metavar="DIR", help="a flight or campaign folder")
    parser.add_argument(
        "--out", type=Path, metavar="DIR", help="where the PNG files go (default: DIR itself)"
    )
    parser.add_argument(
        "--show", action="store_true", help="also open the figures in a window, where one exists"
    )
    parser.set_defaults(handler=run)


def run(args: argparse.Namespace) -> int:
    from mavdq.campaign import files
    from mavdq.plots.canvas import has_display
    from mavdq.plots.flight import is_flight

    folder: Path = args.folder
    if not folder.is_dir():
        raise UserError(f"{folder}: no such folder")
    out: Path = args.out or folder
    if out.exists() and not out.is_dir():
        raise UserError(f"--out {out}: is a file; expected a folder")
    if args.show and not has_display():
        print("mavdq report: no display here: writing the files only")
    try:
        if is_flight(folder):
            from mavdq.plots.flight import draw_flight, read_flight

            paths = draw_flight(read_flight(folder), out, show=args.show)
        elif files.is_campaign(folder):
            from mavdq.plots.campaign import draw_campaign

            campaign = files.read(folder)
            missing = files.incomplete(campaign)
            if missing:
                print(f"mavdq: report: {folder}: {missing}", file=sys.stderr)
            paths = draw_campaign(campaign, out, show=args.show)
        else:
            raise UserError(
                f"{folder}: neither a flight folder (flight.csv) nor a campaign folder "
                f"({files.JSON_NAME} or {files.CSV_NAME})"
            )
    except OSError as exc:
        raise UserError(f"cannot write the figures: {exc.filename}: {exc.strerror}") from None
    for path in paths:
        print(path)
    return 0
