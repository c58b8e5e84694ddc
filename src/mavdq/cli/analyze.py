"""``mavdq analyze CONFIG [--json]``: the Section 4 analysis of a config, per channel."""

from __future__ import annotations

import argparse
import math
from typing import TYPE_CHECKING

from mavdq.cli.common import table_console

if TYPE_CHECKING:
    from mavdq.analysis import ChannelAnalysis
    from mavdq.cli.common import Subparsers
    from mavdq.model.channel_model import ChannelName


def register(subparsers: Subparsers) -> None:
    parser = subparsers.add_parser(
        "analyze",
        help="closed-loop poles, settling, Theorem 1's γ and discrete stability of a config",
        description="Analyse a controller config: per channel the poles of A_iH = A_i - B_i K_i, "
        "damping, 2%% settling time, Hurwitz, filter bandwidth f, Theorem 1's γ, and the "
        "spectral radius of the loop discretised at the config's rate, and the input delay "
        "the loop with its compensator tolerates (Padé).",
    )
    parser.add_argument(
        "config", help="controller config, e.g. configs/x650.yaml, or a shipped name: x650"
    )
    parser.add_argument("--json", action="store_true", help="print JSON instead of a table")
    parser.set_defaults(handler=run)


def _pole_text(pole: complex) -> str:
    if abs(pole.imag) < 1e-9:
        return f"{pole.real:.4g}"
    return f"{pole.real:.4g}{pole.imag:+.4g}j"


def _print_table(
    config_path: str, rate_hz: float, results: dict[ChannelName, ChannelAnalysis]
) -> None:
    from rich.table import Table

    console = table_console()
    table = Table(title=f"{config_path} at {rate_hz:g} Hz")
    for column in (
        "channel",
        "poles of A_iH (rad/s)",
        "min ζ",
        "settle 2%",
        "Hurwitz",
        "f",
        "γ (Thm 1)",
        "γ e_1",
        "ρ discrete",
        "delay margin",
    ):
        table.add_column(column, justify="right" if column != "poles of A_iH (rad/s)" else "left")
    for ch, res in results.items():
        table.add_row(
            ch,
            ", ".join(_pole_text(p) for p in res.poles),
            f"{min(res.damping):.2f}",
            f"{res.settling_s:.2f} s" if math.isfinite(res.settling_s) else "∞",
            "yes" if res.hurwitz else "[red]NO[/red]",
            f"{res.f:g}",
            f"{res.gamma:.4g} ± {res.gamma_accuracy:.1e}",
            f"{res.gamma_e1:.4g}",
            f"{res.discrete_spectral_radius:.4f}",
            f"{1000 * res.delay_margin_s:.0f} ms",
        )
    console.print(table)
    for ch, res in results.items():
        for warning in res.warnings:
            console.print(f"[yellow]warning[/yellow]: {ch}: {warning}")


def run(args: argparse.Namespace) -> int:
    import json

    from mavdq.analysis import analyse
    from mavdq.config import load_controller_config
    from mavdq.config.loader import resolve_path

    config = load_controller_config(resolve_path(args.config))
    results = analyse(config)
    if args.json:
        print(json.dumps({"channels": {ch: res.to_json() for ch, res in results.items()}}))
    else:
        _print_table(args.config, config.loop_rate_hz, results)
    return 0
