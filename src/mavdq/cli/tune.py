"""``mavdq tune CONFIG --out NEW.yaml``: design a config's gains as docs/gain-design.md did by
hand (K_i by pole placement or LQR, f_i by the delay-margin rule, extended's f_o, cascade's
gains on request), print the trade-off of each f, and write the config with those numbers.

The design itself is :mod:`mavdq.tune.design`, the file edit :mod:`mavdq.tune.write`.
"""

from __future__ import annotations

import argparse
import math
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any

from mavdq.errors import UserError

if TYPE_CHECKING:
    import numpy as np
    from rich.console import Console

    from mavdq.cli.common import Subparsers
    from mavdq.config.schema import ControllerConfig
    from mavdq.model.channel_model import ChannelModel, ChannelName
    from mavdq.tune.design import CascadeAxis, FChoice, OuterChoice, TradeOffRow

CHANNEL_NAMES = ("x", "y", "yaw", "z")
CHANNEL_ALIASES = {"xy": ("x", "y")}
CASCADE_NAMES = ("xy", "z")
DEFAULT_GRID = "0.5:20:0.5"
BANDWIDTH_STEP = 0.9
"""a default bandwidth the rules cannot be kept at is lowered by this factor at a time ..."""
MIN_BANDWIDTH_SHARE = 0.5
"""... down to this share of it"""
DEFAULT_NOISE_MAX = "x=12,y=12,yaw=12,z=2"
"""The noise budget f is chosen under where ``--noise-max`` does not name the channel: the
peak gain from position (yaw angle) noise to the channel's input, (rad/s)/m for x and y,
(rad/s)/rad for yaw, thrust/m for z. A short identified delay alone would let the delay
rule pick f at the top of the grid (20 rad/s: 465 (rad/s)/m, so 5 mm of position noise
became 2 rad/s of rate command); these keep configs/x650.yaml's own choices (9.9, 7.2,
1.1) inside."""

SPEC_HELP = (
    "VALUE for every channel, or CH=VALUE[,CH=VALUE...] with CH one of x, y, xy (both), yaw, "
    "z; a bare VALUE first sets the rest: '2,z=3'"
)


def register(subparsers: Subparsers) -> None:
    parser = subparsers.add_parser(
        "tune",
        help="design a config's gains (K_i, f_i, f_o) and write the config with them",
        description="Design the gains of a config as docs/gain-design.md did: K_i per channel "
        "by pole placement (or LQR), f_i the largest f on a grid whose loop keeps a delay "
        "margin of --delay-multiple x --delay (yaw: its own delay and multiple), extended's "
        "f_o by the same rule on the horizontal loop (or a noise budget), cascade's gains "
        "kept unless --cascade-bandwidth. Prints per channel the trade-off of f (Theorem 1's "
        "γ, the delay margin, the noise gain: peak |u/n| from noise n on the measured e_1 to "
        "the channel input u) and writes the input config with only those numbers changed.",
        epilog="Pole placement defaults (docs/gain-design.md): x, y ω_n 1.5 rad/s, ζ 0.8 "
        "(poles -1.2±0.9j), the attitude pole at -5, the rate loop's -1/τ kept; "
        "yaw -ω_n = -2 and the rate loop's -1/τ_ψ kept (no ζ); z ω_n √6 ≈ 2.449, ζ ≈ 1.021 "
        "(poles -2, -3). LQR defaults (Bryson, q = 1/e_max², r = 1/u_max²): x, y q 4:1:0:0 "
        "r 1; yaw q 4:0 r 1; z q 1:0 r 4. Examples: mavdq tune x650 --out my.yaml; "
        "mavdq tune x650 --bandwidth x=2,y=2 --damping 0.7 --out my.yaml; "
        "mavdq tune x650 --method lqr --q x=10:1:0:0 --r z=2 --out my.yaml",
    )
    parser.add_argument("config", help="controller config, e.g. configs/x650.yaml, or x650")
    parser.add_argument(
        "--out",
        type=Path,
        metavar="NEW.yaml",
        help="write the tuned config here (without it only the tables are printed)",
    )
    parser.add_argument(
        "--name",
        help="the tuned config's name (default: --out's file name, where the input has a "
        "name: line of its own; else the name it inherits)",
    )
    design = parser.add_argument_group("nominal gains K_i")
    design.add_argument("--method", choices=("place", "lqr"), default="place")
    design.add_argument(
        "--bandwidth", metavar="SPEC", help=f"place: ω_n of the dominant poles, rad/s; {SPEC_HELP}"
    )
    design.add_argument(
        "--damping",
        metavar="SPEC",
        help="place: ζ > 0 of the pair (x, y, z; yaw has none at rate level); same syntax",
    )
    design.add_argument(
        "--attitude-pole",
        metavar="SPEC",
        help="place: x, y's attitude pole -a, a in rad/s (default 5); x=VALUE, y=, xy= or VALUE",
    )
    design.add_argument(
        "--q",
        metavar="SPEC",
        help="lqr: weights on e_1..e_n, CH=q1:q2[:q3:q4][,CH=...] (x, y four, yaw and z two)",
    )
    design.add_argument("--r", metavar="SPEC", help="lqr: weight on u, > 0; VALUE or CH=VALUE,...")
    robust = parser.add_argument_group("robust filter bandwidths f_i, f_o")
    robust.add_argument(
        "--delay", type=float, default=None, metavar="S",
        help="x, y and z's delay, s; default: each channel's model.delay_s (what mavdq "
        "identify measured), else DESIGN §7's 40 ms",
    )  # fmt: skip
    robust.add_argument(
        "--delay-multiple", type=float, default=3.0, metavar="M",
        help="x, y, z keep a delay margin of M x --delay; default 3",
    )  # fmt: skip
    robust.add_argument(
        "--yaw-delay", type=float, default=None, metavar="S",
        help="yaw's delay, s; default: yaw's model.delay_s, else DESIGN §7's 140 ms",
    )  # fmt: skip
    robust.add_argument(
        "--yaw-delay-multiple", type=float, default=2.0, metavar="M",
        help="yaw keeps a delay margin of M x --yaw-delay; default 2",
    )  # fmt: skip
    robust.add_argument(
        "--f-grid", default=DEFAULT_GRID, metavar="GRID",
        help=f"f (and f_o) tried, rad/s: LO:HI:STEP or a list a,b,c; default {DEFAULT_GRID}",
    )  # fmt: skip
    robust.add_argument(
        "--noise-max", metavar="SPEC",
        help="also keep each channel's noise gain at most this (u per unit of e_1); "
        f"same syntax as --bandwidth; a channel it does not name keeps {DEFAULT_NOISE_MAX}'s",
    )  # fmt: skip
    robust.add_argument(
        "--fo-noise-max", type=float, metavar="G",
        help="extended: the largest f_o whose noise gain (rad/s per m) is at most G; "
        "without it, f_o is the delay rule's or, where the delay does not bind, the config's",
    )  # fmt: skip
    robust.add_argument(
        "--full-table", action="store_true", help="show every f of the grid, not a selection"
    )
    parser.add_argument(
        "--cascade-bandwidth",
        metavar="SPEC",
        help="scale cascade's position and velocity gains so its linearised position loop has "
        "this ω_n, rad/s, damping kept: VALUE or xy=VALUE,z=VALUE (default: gains kept)",
    )
    parser.set_defaults(handler=run)


# --- option parsing (pure) -------------------------------------------------------------------


def parse_spec(
    option: str, text: str, names: tuple[str, ...], explicit: set[str] | None = None
) -> dict[str, str]:
    """``VALUE`` or ``CH=VALUE,...`` → ``{channel: value text}``; a bare value sets every
    channel of ``names``, the ``xy`` alias both x and y. ``explicit`` collects the channels
    named (not set by a bare value)."""
    out: dict[str, str] = {}
    for raw in text.split(","):
        item = raw.strip()
        if not item:
            raise UserError(f"{option} {text!r}: an empty entry; expected {_syntax(names)}")
        if "=" not in item:
            out.update(dict.fromkeys(names, item))
            continue
        name, _, value = (part.strip() for part in item.partition("="))
        targets = (name,) if name in names else CHANNEL_ALIASES.get(name, (name,))
        if not set(targets) <= set(names):
            raise UserError(
                f"{option} {text!r}: unknown channel {name!r}; expected one of "
                f"{', '.join(_known(names))}"
            )
        out.update(dict.fromkeys(targets, value))
        if explicit is not None:
            explicit.update(targets)
    return out


def _known(names: tuple[str, ...]) -> list[str]:
    aliases = [a for a, chs in CHANNEL_ALIASES.items() if set(chs) <= set(names)]
    return [*names, *aliases] if "xy" not in names else list(names)


def _syntax(names: tuple[str, ...]) -> str:
    return f"VALUE or CH=VALUE,... with CH in {', '.join(_known(names))}"


def parse_number(
    option: str, text: str, *, positive: bool = True, allow_zero: bool = False
) -> float:
    try:
        value = float(text)
    except ValueError:
        raise UserError(f"{option}: {text!r} is not a number") from None
    if not math.isfinite(value) or value < 0.0 or (value == 0.0 and not allow_zero and positive):
        bound = ">= 0" if allow_zero else "> 0"
        raise UserError(f"{option}: {text!r}: expected a number {bound}")
    return value


def parse_numbers(option: str, text: str | None, names: tuple[str, ...]) -> dict[str, float]:
    """``--bandwidth``-style numbers per channel (:func:`parse_spec`), each > 0."""
    if text is None:
        return {}
    named: set[str] = set()
    spec = parse_spec(option, text, names, named)
    return {
        ch: parse_number(f"{option} {ch}" if ch in named else option, value)
        for ch, value in spec.items()
    }


def parse_weights(option: str, text: str | None) -> dict[str, tuple[float, ...]]:
    """``--q``: colon-separated weights >= 0 per channel."""
    if text is None:
        return {}
    named: set[str] = set()
    spec = parse_spec(option, text, CHANNEL_NAMES, named)
    return {
        ch: tuple(
            parse_number(f"{option} {ch}" if ch in named else option, part, allow_zero=True)
            for part in value.split(":")
        )
        for ch, value in spec.items()
    }


def parse_grid(text: str) -> list[float]:
    """``LO:HI:STEP`` (both ends included) or ``a,b,c``: positive rad/s."""
    if ":" in text:
        parts = text.split(":")
        if len(parts) != 3:
            raise UserError(f"--f-grid {text!r}: expected LO:HI:STEP or a list a,b,c")
        low, high, step = (parse_number("--f-grid", p) for p in parts)
        if high < low:
            raise UserError(f"--f-grid {text!r}: HI below LO")
        count = math.floor((high - low) / step + 1e-9) + 1
        if count > 400:
            raise UserError(f"--f-grid {text!r}: {count} values; expected at most 400")
        return [round(low + k * step, 9) for k in range(count)]
    values = [parse_number("--f-grid", p) for p in text.split(",")]
    return sorted(set(values))


# --- the design --------------------------------------------------------------------------------


@dataclass(frozen=True)
class ChannelDesign:
    channel: ChannelName
    model: ChannelModel
    K: np.ndarray
    asked_poles: np.ndarray | None
    """pole placement's targets; None for LQR"""
    achieved_poles: np.ndarray
    choice: FChoice
    delay: float
    multiple: float
    bandwidth_lowered: tuple[float, float] | None = None
    """(default, used) when the default bandwidth was lowered to keep the rules"""

    @property
    def f(self) -> float:
        assert self.choice.f is not None
        return self.choice.f


def channel_delay(args: argparse.Namespace, config: ControllerConfig, ch: ChannelName) -> float:
    """The delay ``ch``'s margin rule multiplies: the option, else the config's identified
    ``model.delay_s``, else DESIGN §7's figure for SITL (40 ms; yaw 140 ms)."""
    from mavdq.tune.design import DEFAULT_DELAY_S, DEFAULT_YAW_DELAY_S

    given = args.yaw_delay if ch == "yaw" else args.delay
    if given is not None:
        return float(given)
    identified = getattr(getattr(config.channels, ch).model, "delay_s", None)
    if identified is not None:
        return float(identified)
    return DEFAULT_YAW_DELAY_S if ch == "yaw" else DEFAULT_DELAY_S


def _same_model(one: ChannelModel, other: ChannelModel) -> bool:
    """The same dynamics (x and y usually are): one design serves both."""
    return one.a == other.a and one.b == other.b


def _rounded(values: Any) -> list[float]:
    """K as written to the file (six digits): every number printed is of what is flown."""
    from mavdq.tune.write import format_number

    return [float(format_number(float(v))) for v in values]


def _design_channels(
    args: argparse.Namespace, config: ControllerConfig, grid: list[float]
) -> dict[ChannelName, ChannelDesign]:
    import numpy as np

    from mavdq.model.channel_model import CHANNELS, channel_models
    from mavdq.tune import design

    bandwidth: dict[str, float] = {str(ch): w for ch, w in design.DEFAULT_BANDWIDTH.items()}
    given_bandwidth = parse_numbers("--bandwidth", args.bandwidth, CHANNEL_NAMES)
    bandwidth.update(given_bandwidth)
    explicit_damping: set[str] = set()
    damping_spec = (
        parse_spec("--damping", args.damping, CHANNEL_NAMES, explicit_damping)
        if args.damping is not None
        else {}
    )
    attitude = parse_numbers("--attitude-pole", args.attitude_pole, ("x", "y"))
    q = parse_weights("--q", args.q)
    r = parse_numbers("--r", args.r, CHANNEL_NAMES)
    noise_max = {
        **parse_numbers("--noise-max", DEFAULT_NOISE_MAX, CHANNEL_NAMES),
        **parse_numbers("--noise-max", args.noise_max, CHANNEL_NAMES),
    }
    if args.method == "place" and (args.q or args.r):
        raise UserError("--q and --r are LQR weights: give them with --method lqr")
    if args.method == "lqr" and (args.bandwidth or args.damping or args.attitude_pole):
        raise UserError("--bandwidth, --damping, --attitude-pole are for --method place, not lqr")
    models = channel_models(config)
    designs: dict[ChannelName, ChannelDesign] = {}
    for ch in CHANNELS:
        model = models[ch]

        def gains(
            omega: float, ch: ChannelName = ch, model: ChannelModel = model
        ) -> tuple[np.ndarray, np.ndarray | None]:
            """K for bandwidth ``omega`` (pole placement) or the LQR weights, rounded."""
            try:
                if args.method == "place":
                    zeta: float | None = None
                    if ch in damping_spec and (ch in explicit_damping or design.has_pair(model)):
                        label = f"--damping {ch}" if ch in explicit_damping else "--damping"
                        zeta = parse_number(label, damping_spec[ch])
                    poles = design.target_poles(
                        model, omega, zeta, attitude.get(ch, design.DEFAULT_ATTITUDE_POLE)
                    )
                    return np.array(_rounded(design.place(model, poles))), poles
                K = design.lqr(
                    model, q.get(ch, design.DEFAULT_Q[ch]), r.get(ch, design.DEFAULT_R[ch])
                )
                return np.array(_rounded(K)), None
            except design.DesignError as exc:
                raise UserError(str(exc)) from None

        delay = channel_delay(args, config, ch)
        multiple = args.yaw_delay_multiple if ch == "yaw" else args.delay_multiple
        # A default bandwidth too fast for the vehicle's delay is lowered in steps until
        # the rules can be kept (a slow, late rate loop: docs/identify.md); one the user
        # asked for is kept, and a rule it cannot keep is the error below.
        omega = bandwidth[ch]
        lowest = omega * MIN_BANDWIDTH_SHARE
        while True:
            K, asked = gains(omega)
            previous = designs.get("x")
            if (
                ch == "y"
                and previous is not None
                and _same_model(previous.model, model)
                and np.array_equal(previous.K, K)
                and noise_max.get("y") == noise_max.get("x")
                and previous.choice.required_margin_s == delay * multiple
            ):
                choice = previous.choice
            else:
                choice = design.choose_f(model, K, grid, delay * multiple, noise_max.get(ch))
            can_lower = args.method == "place" and ch not in given_bandwidth
            if choice.f is not None or not can_lower or omega * BANDWIDTH_STEP < lowest:
                break
            omega *= BANDWIDTH_STEP
        if choice.f is None:
            best = max(choice.margins, key=lambda fm: fm[1])
            budget = f" and a noise gain <= {noise_max[ch]:g}" if ch in noise_max else ""
            lowered = f" even at bandwidth {omega:.3g} rad/s" if omega < bandwidth[ch] else ""
            raise UserError(
                f"channel {ch}: no f in {grid[0]:g}..{grid[-1]:g} rad/s keeps a delay margin of "
                f"{multiple:g} x {1000 * delay:.0f} ms = {1000 * delay * multiple:.0f} ms{budget}"
                f"{lowered} (best {1000 * best[1]:.0f} ms at f = {best[0]:g}): lower the "
                "channel's bandwidth, or --delay-multiple"
                + (
                    ""
                    if config.input == "rate"
                    else f"; {1000 * delay:.0f} ms is a rate loop's delay, a torque-level "
                    "loop's own is --delay (e.g. one period of its rate)"
                )
            )
        designs[ch] = ChannelDesign(
            channel=ch,
            model=model,
            K=K,
            asked_poles=asked,
            achieved_poles=design.closed_loop_poles(model, K),
            choice=choice,
            delay=delay,
            multiple=multiple,
            bandwidth_lowered=(bandwidth[ch], omega) if omega < bandwidth[ch] else None,
        )
    return designs


def _trade_off_tables(
    designs: dict[ChannelName, ChannelDesign],
    config: ControllerConfig,
    grid: list[float],
    full: bool,
) -> list[tuple[list[ChannelName], list[TradeOffRow]]]:
    """Per group of channels with the same model and K (x and y, usually): the rows."""
    import numpy as np

    from mavdq.tune import design

    groups: list[tuple[list[ChannelName], list[TradeOffRow]]] = []
    done: dict[ChannelName, int] = {}
    for ch, d in designs.items():
        same = next(
            (
                i
                for other, i in done.items()
                if _same_model(designs[other].model, d.model)
                and np.array_equal(designs[other].K, d.K)
                and designs[other].choice == d.choice
            ),
            None,
        )
        if same is not None:
            groups[same][0].append(ch)
            done[ch] = same
            continue
        current = getattr(config.channels, ch).f
        fs = sorted(grid) if full else design.shown_f(grid, d.choice.f, [current])
        required = d.delay * d.multiple
        rows = [design.trade_off_row(d.model, d.K, f, required, d.choice.margin_at(f)) for f in fs]
        done[ch] = len(groups)
        groups.append(([ch], rows))
    return groups


@dataclass(frozen=True)
class OuterDesign:
    """extended's f_o: the choice, the step peaks of the rows shown, paper's step peak."""

    choice: OuterChoice
    peaks: dict[float, float]
    paper_peak: float


@dataclass(frozen=True)
class Tuning:
    """Everything ``tune`` designed, for the printer and the writer."""

    designs: dict[ChannelName, ChannelDesign]
    tables: list[tuple[list[ChannelName], list[TradeOffRow]]]
    outer: OuterDesign | None
    cascade: tuple[dict[str, float], list[CascadeAxis]] | None


def _design_outer(
    args: argparse.Namespace,
    config: ControllerConfig,
    designs: dict[ChannelName, ChannelDesign],
    grid: list[float],
) -> OuterDesign | None:
    import numpy as np

    from mavdq.tune import design

    if config.extended is None:
        return None
    x, y = designs["x"], designs["y"]
    loops = [design.HorizontalDesign(d.model, d.K, d.f) for d in (x, y)]
    if _same_model(x.model, y.model) and np.array_equal(x.K, y.K) and x.f == y.f:
        loops = loops[:1]
    try:
        choice = design.choose_f_o(
            loops,
            grid,
            max(x.delay, y.delay) * x.multiple,
            config.extended.f_o,
            args.fo_noise_max,
        )
    except design.DesignError as exc:
        raise UserError(str(exc)) from None
    fs = [r.f_o for r in choice.rows]
    shown = fs if args.full_table else design.shown_f(fs, choice.f_o, [config.extended.f_o])
    peaks = {f_o: design.step_peak(loops, f_o) for f_o in shown}
    return OuterDesign(choice, peaks, design.step_peak(loops, None))


def _design_cascade(
    args: argparse.Namespace, config: ControllerConfig
) -> tuple[dict[str, float], list[CascadeAxis]] | None:
    from mavdq.tune import design

    if args.cascade_bandwidth is None:
        return None
    cascade = getattr(config, "cascade", None)
    if cascade is None:
        raise UserError(f"--cascade-bandwidth: config {config.name} has no cascade: section")
    bandwidth = parse_numbers("--cascade-bandwidth", args.cascade_bandwidth, CASCADE_NAMES)
    try:
        return design.scale_cascade(cascade.model_dump(), bandwidth)
    except design.DesignError as exc:
        raise UserError(str(exc)) from None


# --- printing ----------------------------------------------------------------------------------


def _pole(p: complex) -> str:
    if abs(p.imag) < 1e-9:
        return f"{p.real:.4g}"
    return f"{p.real:.4g}{p.imag:+.4g}j"


def _poles(poles: Any) -> str:
    return ", ".join(_pole(complex(p)) for p in poles)


def _vector(values: Any) -> str:
    return "[" + ", ".join(f"{float(v):.5g}" for v in values) + "]"


def _noise_unit(config: ControllerConfig, ch: str) -> str:
    if config.input == "rate":
        return {"x": "(rad/s)/m", "y": "(rad/s)/m", "yaw": "(rad/s)/rad", "z": "thrust/m"}[ch]
    return "u/rad" if ch == "yaw" else "u/m"


def _marks(value: float, chosen: float, current: float) -> str:
    marks = []
    if value == chosen:
        marks.append("[bold]◀ chosen[/bold]")
    if value == current:
        marks.append("(input config)")
    return " ".join(marks)


def _margin_cell(margin: float, meets: bool) -> str:
    text = f"{1000 * margin:.0f} ms"
    return text if meets else f"[red]{text}[/red]"


def _print_summary(
    console: Console, source: str, method: str, config: ControllerConfig, tuning: Tuning
) -> None:
    from rich.table import Table

    table = Table(title=f"{source}: K_i by {method}, f_i by the delay margin")
    columns = ("channel", "poles asked", "poles of A_iH", "K_i input → tuned", "f input → tuned")
    for column in (*columns, "rule"):
        table.add_column(column, justify="right" if column == "channel" else "left")
    for ch, d in tuning.designs.items():
        gains = getattr(config.channels, ch)
        table.add_row(
            ch,
            _poles(d.asked_poles) if d.asked_poles is not None else "(LQR)",
            _poles(d.achieved_poles),
            f"{_vector(gains.K)} → {_vector(d.K)}",
            f"{gains.f:g} → {d.f:g}",
            f"margin ≥ {d.multiple:g} × {1000 * d.delay:.0f} ms",
        )
    console.print(table)
    for ch, d in tuning.designs.items():
        if d.bandwidth_lowered is not None:
            default, used = d.bandwidth_lowered
            console.print(
                f"{ch}: bandwidth lowered from the default {default:g} to {used:.3g} rad/s: at "
                f"the default no f keeps {d.multiple:g} × {1000 * d.delay:.0f} ms (give "
                "--bandwidth to choose it yourself)",
                highlight=False,
            )


def _print_trade_offs(console: Console, config: ControllerConfig, tuning: Tuning) -> None:
    from rich.table import Table

    for channels, rows in tuning.tables:
        d = tuning.designs[channels[0]]
        current = getattr(config.channels, channels[0]).f
        budget = d.choice.noise_max
        extra = f", noise gain ≤ {budget:g}" if budget is not None else ""
        table = Table(
            title=f"{', '.join(channels)}: what f costs (K = {_vector(d.K)}; rule: delay "
            f"margin ≥ {1000 * d.choice.required_margin_s:.0f} ms{extra})"
        )
        noise = f"noise gain {_noise_unit(config, channels[0])}"
        for column in ("f (rad/s)", "γ (Thm 1)", "γ e_1", "delay margin", noise, ""):
            table.add_column(column, justify="right" if column else "left")
        for row in rows:
            table.add_row(
                f"{row.f:g}",
                f"{row.gamma:.4g}",
                f"{row.gamma_e1:.4g}",
                _margin_cell(row.delay_margin_s, row.meets_rule),
                f"{row.noise_gain:.3g}",
                _marks(row.f, d.f, current),
            )
        console.print(table)


def _print_outer(console: Console, config: ControllerConfig, outer: OuterDesign) -> None:
    from rich.table import Table

    assert config.extended is not None
    choice = outer.choice
    table = Table(
        title="extended f_o (x, y with the translational compensator; rule: delay margin ≥ "
        f"{1000 * choice.required_margin_s:.0f} ms)"
    )
    columns = ("f_o (rad/s)", "peak e_1, step of d", "delay margin", "noise gain (rad/s)/m")
    for column in (*columns, ""):
        table.add_column(column, justify="right" if column else "left")
    for row in choice.rows:
        if row.f_o in outer.peaks:
            table.add_row(
                f"{row.f_o:g}",
                f"{outer.peaks[row.f_o]:.3g} m/(m/s²)",
                _margin_cell(row.delay_margin_s, row.meets_rule),
                f"{row.noise_gain:.3g}",
                _marks(row.f_o, choice.f_o, config.extended.f_o),
            )
    console.print(table)
    console.print(f"paper (no f_o): peak e_1 {outer.paper_peak:.3g} m per m/s² step of d")
    if not choice.delay_binds:
        margins = {round(r.delay_margin_s, 3) for r in choice.rows}
        spread = "for every f_o on the grid" if len(margins) == 1 else "or more on the whole grid"
        console.print(
            f"f_o: the delay does not bind it (margin {1000 * min(margins):.0f} ms {spread}: the "
            "translational compensator reads the applied attitude, so the rate loop's delay is "
            "no model error to it)"
        )
    if choice.reason == "kept":
        reason = f"kept the config's {choice.f_o:g} (give --fo-noise-max to choose by noise)"
    elif choice.reason == "noise budget":
        reason = f"{choice.f_o:g}, the largest with a noise gain ≤ {choice.noise_max:g}"
    else:
        reason = f"{choice.f_o:g}, the largest the delay rule allows"
    console.print(f"f_o: {reason}")


def _print_cascade(
    console: Console,
    config: ControllerConfig,
    cascade: tuple[dict[str, float], list[CascadeAxis]] | None,
) -> None:
    from rich.table import Table

    from mavdq.tune.design import CASCADE_KEYS

    if cascade is None:
        if getattr(config, "cascade", None) is not None:
            console.print(
                "cascade: gains kept as the config has them (PX4's parameters, not designed "
                "from the channel models; --cascade-bandwidth xy=...,z=... scales its position "
                "loop)"
            )
        return
    new, axes = cascade
    table = Table(title="cascade: linearised position loop (ideal attitude), damping kept")
    for column in ("axis", "ω_n input → tuned", "poles input", "poles tuned", "gains tuned"):
        table.add_column(column)
    for axis in axes:
        table.add_row(
            axis.axis,
            f"{axis.omega_before:.3g} → {axis.omega_after:.3g} rad/s",
            _poles(axis.poles_before),
            _poles(axis.poles_after),
            ", ".join(f"{k} {new[k]:.4g}" for k in CASCADE_KEYS[axis.axis]),
        )
    console.print(table)
    for axis in axes:
        for warning in axis.warnings:
            console.print(f"[yellow]warning[/yellow]: cascade {axis.axis}: {warning}")


# --- writing -----------------------------------------------------------------------------------


def _delay_options(args: argparse.Namespace) -> tuple[tuple[str, float | None], ...]:
    """The delay rule's options and their values (None: not given)."""
    return (
        ("--delay", args.delay),
        ("--delay-multiple", args.delay_multiple),
        ("--yaw-delay", args.yaw_delay),
        ("--yaw-delay-multiple", args.yaw_delay_multiple),
    )


def _header(source: str, args: argparse.Namespace, tuning: Tuning) -> list[str]:
    from importlib.metadata import version

    how = f"--method {args.method}"
    flags = ("bandwidth", "damping", "attitude_pole", "q", "r", "noise_max", "cascade_bandwidth")
    for flag in flags:
        value = getattr(args, flag)
        if value is not None:
            how += f" --{flag.replace('_', '-')} {value}"
    if args.fo_noise_max is not None:
        how += f" --fo-noise-max {args.fo_noise_max:g}"
    for option, number in _delay_options(args):
        if number is not None:
            how += f" {option} {number:g}"
    if args.name is not None:
        how += f" --name {args.name}"
    lines = [
        f"Tuned by `mavdq tune {source} {how}` (mavdq {version('mavdq')}): f searched on "
        f"{args.f_grid} rad/s for the delay margin each line names:",
    ]
    for ch, d in tuning.designs.items():
        margin = d.choice.margin_at(d.f) or 0.0
        if d.bandwidth_lowered is not None:
            lines.append(
                f"  {ch}: bandwidth {d.bandwidth_lowered[1]:.3g} rad/s (the default "
                f"{d.bandwidth_lowered[0]:g} lowered until the delay rule held)"
            )
        lines.append(
            f"  {ch}: poles {_poles(d.achieved_poles)}; f {d.f:g} (delay margin "
            f"{1000 * margin:.0f} ms >= {d.multiple:g} x {1000 * d.delay:.0f} ms, noise gain "
            f"<= {d.choice.noise_max:g})"
        )
    if tuning.outer is not None:
        lines.append(f"  extended.f_o {tuning.outer.choice.f_o:g} ({tuning.outer.choice.reason})")
    if tuning.cascade is not None:
        lines.append(
            "  cascade: position loops scaled to ω_n "
            + ", ".join(f"{a.axis} {a.omega_after:.3g} rad/s" for a in tuning.cascade[1])
        )
    return lines


def _values(args: argparse.Namespace, tuning: Tuning, source: Path) -> dict[tuple[str, ...], Any]:
    """What the tuned config changes of ``source`` (the input config's file)."""
    from mavdq.config.loader import read_yaml_mapping
    from mavdq.tune.design import CASCADE_KEYS

    values: dict[tuple[str, ...], Any] = {}
    for ch, d in tuning.designs.items():
        values[("channels", ch, "K")] = [float(k) for k in d.K]
        values[("channels", ch, "f")] = d.f
    if tuning.outer is not None:
        values[("extended", "f_o")] = tuning.outer.choice.f_o
    if tuning.cascade is not None:
        new, axes = tuning.cascade
        for axis in axes:
            for key in CASCADE_KEYS[axis.axis]:
                values[("cascade", key)] = new[key]
    if args.name is not None:
        values[("name",)] = args.name
    elif args.out is not None and "name" in read_yaml_mapping(source):
        # as identify names its config: a flight's report then says which one flew
        values[("name",)] = args.out.stem
    return values


def run(args: argparse.Namespace) -> int:
    from mavdq.cli.common import check_out_file, move_into_place, table_console
    from mavdq.config import load_controller_config
    from mavdq.config.loader import resolve_path
    from mavdq.tune.write import write_config

    source = resolve_path(args.config)
    config = load_controller_config(source)
    for option, value in _delay_options(args):
        if value is not None:
            parse_number(option, repr(value))
    grid = parse_grid(args.f_grid)
    out: Path | None = args.out
    if out is not None and out.resolve() == source.resolve():
        raise UserError(f"--out {out}: that is the input config; tune never overwrites its input")
    if out is not None and not out.parent.is_dir():
        raise UserError(f"--out {out}: no such folder {out.parent}")
    if out is not None:
        check_out_file(out)
    if args.fo_noise_max is not None:
        parse_number("--fo-noise-max", repr(args.fo_noise_max))
    cascade = _design_cascade(args, config)  # first: it is quick, and may refuse the options
    designs = _design_channels(args, config, grid)
    tuning = Tuning(
        designs=designs,
        tables=_trade_off_tables(designs, config, grid, args.full_table),
        outer=_design_outer(args, config, designs, grid),
        cascade=cascade,
    )
    console = table_console()
    _print_summary(console, args.config, args.method, config, tuning)
    _print_trade_offs(console, config, tuning)
    if tuning.outer is not None:
        _print_outer(console, config, tuning.outer)
    _print_cascade(console, config, tuning.cascade)
    if out is None:
        console.print("no --out: nothing written")
        return 0
    # Written beside the target (relative paths resolve alike), checked, then moved into
    # place: a config that does not load is never left behind.
    staged = out.with_name(f".{out.name}.partial")
    try:
        written = write_config(
            source, staged, _values(args, tuning, source), _header(args.config, args, tuning)
        )
        tuned = load_controller_config(staged)
        for ch, d in designs.items():
            if list(getattr(tuned.channels, ch).K) != [float(k) for k in d.K]:
                raise UserError(
                    f"{out}: channels.{ch}.K did not come out as designed (a bug in tune)"
                )
    except OSError as exc:  # write_config's own writes: the folder changed since the check
        staged.unlink(missing_ok=True)
        raise UserError(f"--out {out}: cannot write it: {exc.strerror}") from None
    except BaseException:
        staged.unlink(missing_ok=True)
        raise
    move_into_place(staged, out)
    how = "the input's lines, values replaced" if written.how == "edited" else "regenerated"
    console.print(f"wrote {out} ({how}); check it with: mavdq analyze {out}")
    return 0
