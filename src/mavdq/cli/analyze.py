"""``mavdq analyze CONFIG [--json]``: the Section 4 analysis of a config, per channel, and,
where the config has an ``extended:`` section, x and y under an acceleration-level
disturbance with and without the translational compensator."""

from __future__ import annotations

import argparse
import math
from typing import TYPE_CHECKING

from mavdq.cli.common import table_console

if TYPE_CHECKING:
    from mavdq.analysis import ChannelAnalysis, HorizontalAnalysis
    from mavdq.cli.common import Subparsers
    from mavdq.model.channel_model import ChannelName


def register(subparsers: Subparsers) -> None:
    parser = subparsers.add_parser(
        "analyze",
        help="closed-loop poles, settling, Theorem 1's γ and discrete stability of a config",
        description="Analyse a controller config: per channel the poles of A_iH = A_i - B_i K_i, "
        "damping, 2% settling time, Hurwitz, filter bandwidth f, Theorem 1's γ, and the "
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


def _print_horizontal(results: dict[ChannelName, HorizontalAnalysis]) -> None:
    from rich.table import Table

    console = table_console()
    first = next(iter(results.values()))
    table = Table(
        title=f"x, y under an acceleration-level disturbance d (wind, a bias): paper | "
        f"extended (f_o = {first.f_o:g} rad/s)"
    )
    for column in (
        "channel",
        "steady e_1 per d",
        "peak e_1, step of d",
        "∫|e_1|, impulse of d",
        "slowest pole (rad/s)",
        "delay margin",
    ):
        table.add_column(column, justify="left" if column == "channel" else "right")
    for ch, res in results.items():
        table.add_row(
            ch,
            " | ".join(f"{v:.3g} m/(m/s²)" if abs(v) > 1e-9 else "0" for v in res.dc_gain),
            " | ".join(f"{v:.3g} m" for v in res.step_peak),
            " | ".join(f"{v:.3g}" for v in res.gamma_acc),
            " | ".join(_pole_text(p) for p in res.slowest_pole),
            " | ".join(f"{1000 * v:.0f} ms" for v in res.delay_margin_s),
        )
    console.print(table)


def run(args: argparse.Namespace) -> int:
    import json

    from mavdq.analysis import analyse, analyse_horizontal
    from mavdq.config import load_controller_config
    from mavdq.config.loader import resolve_path

    config = load_controller_config(resolve_path(args.config))
    results = analyse(config)
    horizontal = analyse_horizontal(config) if config.extended is not None else None
    if args.json:
        out: dict[str, object] = {"channels": {ch: res.to_json() for ch, res in results.items()}}
        if horizontal is not None:
            out["extended"] = {ch: res.to_json() for ch, res in horizontal.items()}
        print(json.dumps(out))
    else:
        _print_table(args.config, config.loop_rate_hz, results)
        if horizontal is not None:
            _print_horizontal(horizontal)
    return 0
