"""What the ``mavdq`` sub-commands share: the link options, the console, the error printer.

Imported while ``mavdq --help`` builds its parser, so nothing heavy at module level:
rich, asyncio and the link layer are imported by the functions that use them.
"""

from __future__ import annotations

import argparse
import contextlib
import functools
import io
import os
import sys
import time
from collections.abc import Callable
from datetime import UTC, datetime
from pathlib import Path
from typing import IO, TYPE_CHECKING, Any

from mavdq.errors import UserError

if TYPE_CHECKING:
    import asyncio

    from rich.console import Console

    from mavdq.service.runner import Backend, LinkChoice

    Subparsers = argparse._SubParsersAction[argparse.ArgumentParser]
    """what ``register(subparsers)`` of each sub-command module adds its parser to"""

Handler = Callable[[argparse.Namespace], int]
"""a sub-command's ``run``: the parsed options in, the process exit code out"""

AUTOPILOTS = ("px4", "ardupilot")
"""``--autopilot`` choices: the link profiles (mavdq.link.profiles.PROFILES) and the mock's
flavours (mavdq.sim.autopilot.FLAVOURS), named here so --help needs neither; a test holds
the three equal."""

CONNECT_EXAMPLES = (
    "udpin:0.0.0.0:14540 (PX4 SITL), tcp:127.0.0.1:5760 (ArduPilot SITL), "
    "/dev/ttyUSB0 (with --baud)"
)
SIGNING_KEY_HELP = (
    "MAVLink 2 signing: sign what mavdq sends, reject unsigned or wrongly signed messages; "
    "FILE holds 32 raw bytes, 64 hex digits or a passphrase (hashed with SHA-256 as "
    "MAVProxy's 'signing setup' does)"
)


def add_signing_key(
    parser: argparse.ArgumentParser | argparse._ArgumentGroup, help: str = SIGNING_KEY_HELP
) -> None:
    parser.add_argument("--signing-key", type=Path, metavar="FILE", help=help)


def add_link_options(parser: argparse.ArgumentParser, *, verb: str, builtin_mock: bool) -> None:
    """``--connect --baud --sysid --autopilot --signing-key``, one wording for every client
    command. ``builtin_mock``: no ``--connect`` means the built-in mock (``fly``); without
    it ``--connect`` is required (``preflight``)."""
    group = parser.add_argument_group("link to the autopilot")
    group.add_argument(
        "--connect",
        required=not builtin_mock,
        metavar="URL",
        help=CONNECT_EXAMPLES + ("; default: the built-in mock" if builtin_mock else ""),
    )
    group.add_argument("--baud", type=int, help="serial baud rate, e.g. 921600")
    group.add_argument(
        "--sysid", type=int, help=f"{verb} this system id (default: first autopilot heard)"
    )
    group.add_argument(
        "--source-system",
        type=int,
        metavar="ID",
        help="mavdq's own MAVLink system id (default: the config's link.system_id, 255)",
    )
    group.add_argument(
        "--source-component",
        type=int,
        metavar="ID",
        help="mavdq's own MAVLink component id (default: the config's link.component_id, 190)",
    )
    mock = "; with the built-in mock, its flavour (default px4)" if builtin_mock else ""
    group.add_argument(
        "--autopilot",
        choices=AUTOPILOTS,
        help=f"force the autopilot profile (default: from HEARTBEAT){mock}",
    )
    add_signing_key(group)


def add_mock_options(
    parser: argparse.ArgumentParser | argparse._ArgumentGroup,
) -> None:
    """``--realtime --scenario --seed``: how the built-in mock flies (no ``--connect``)."""
    parser.add_argument(
        "--realtime", action="store_true", help="fly the built-in mock at wall-clock speed"
    )
    # None, not the mock's default, so that a real link can refuse them given at all.
    parser.add_argument(
        "--scenario",
        help="built-in mock disturbance scenario (configs/mock-x650.yaml; default: default)",
    )
    parser.add_argument("--seed", type=int, help="built-in mock random seed (default 0)")


def new_flight_folder(root: Path, name: str) -> Path:
    """``root/YYYYmmdd-HHMMSS-name`` (``-2``, ``-3``, ... when taken): where a flight's
    log goes; not made here."""
    stamp = datetime.now(UTC).strftime("%Y%m%d-%H%M%S")
    folder = root / f"{stamp}-{name}"
    suffix = 1
    while folder.exists():
        suffix += 1
        folder = root / f"{stamp}-{name}-{suffix}"
    return folder


def link_choice(args: argparse.Namespace, backend: Backend = "pymavlink") -> LinkChoice:
    """Where ``fly`` and ``identify`` fly, from the link and mock options: the built-in mock
    without ``--connect``; the signing key loaded; options that do not go together refused."""
    from mavdq.link.codec import SigningKey
    from mavdq.service.runner import LinkChoice

    if args.connect is None and args.baud is not None:
        raise UserError("--baud needs --connect with a serial device")
    if args.connect is not None and args.realtime:
        raise UserError("--realtime is for the built-in mock; a real link is always real time")
    if args.connect is not None and (args.scenario is not None or args.seed is not None):
        option = "--scenario" if args.scenario is not None else "--seed"
        raise UserError(
            f"{option} is for the built-in mock; over --connect the vehicle flies what it "
            "meets (for a mock's scenario there: mavdq sim --scenario/--seed)"
        )
    if args.connect is None and args.sysid is not None:
        raise UserError("--sysid needs --connect (the built-in mock is system 1)")
    if args.seed is not None:
        check_seed(args.seed)
    signing = None
    if args.signing_key is not None:
        from mavdq.link.signing import load_secret

        signing = SigningKey(load_secret(args.signing_key))
    return LinkChoice(
        url=args.connect,
        baud=args.baud,
        sysid=args.sysid,
        mock_autopilot=args.autopilot or "px4",
        mock_scenario="default" if args.scenario is None else args.scenario,
        mock_seed=0 if args.seed is None else args.seed,
        realtime=args.realtime,
        signing=signing,
        backend=backend,
        source_system=args.source_system,
        source_component=args.source_component,
    )


def check_creatable(option: str, path: Path, *, in_place: bool = False) -> None:
    """``path`` can be made later: its nearest existing ancestor is a folder a file can be
    made in. Tried, not only read from the mode bits: root passes every ``os.access``
    test, and a read-only mount, ``chattr +i`` or /proc still refuse the write.
    ``in_place``: a file that exists is overwritten where it is (its folder need not take
    new files), so it is the file that is tried."""
    import tempfile

    if in_place and path.is_file():
        try:
            with path.open("a"):
                pass
        except OSError as exc:
            raise UserError(f"{option} {path}: cannot be written ({exc.strerror})") from None
        return
    ancestor = path.parent
    while not ancestor.exists() and ancestor != ancestor.parent:
        ancestor = ancestor.parent
    if not ancestor.is_dir():
        raise UserError(f"{option} {path}: cannot be created, {ancestor} is not a folder")
    try:
        handle, probe = tempfile.mkstemp(prefix=".mavdq-probe-", dir=ancestor)
    except OSError as exc:
        raise UserError(
            f"{option} {path}: cannot be created, {ancestor} is not writable ({exc.strerror})"
        ) from None
    os.close(handle)
    os.unlink(probe)


def check_out_file(out: Path) -> None:
    """``--out FILE`` for a config: not a folder, and writable (checked before anything
    flies: a flight's result must never be lost to its output)."""
    if out.is_dir():
        raise UserError(
            f"--out {out}: that is a folder; give the config file to write, "
            f"e.g. --out {out / 'my-quad.yaml'}"
        )
    check_creatable("--out", out)


def move_into_place(staged: Path, out: Path) -> None:
    """The checked ``staged`` file renamed to ``out``; nothing left behind when it cannot
    be (a UserError naming ``out``)."""
    try:
        os.replace(staged, out)
    except OSError as exc:
        staged.unlink(missing_ok=True)
        raise UserError(f"--out {out}: cannot write it: {exc.strerror}") from None


def check_system_ids(args: argparse.Namespace) -> None:
    """``--sysid``, ``--source-system`` and ``--source-component``: MAVLink ids, 1..255."""
    for flag, value, kind in (
        ("--sysid", args.sysid, "system"),
        ("--source-system", args.source_system, "system"),
        ("--source-component", args.source_component, "component"),
    ):
        if value is not None and not 1 <= value <= 255:
            raise UserError(f"{flag} {value}: expected a MAVLink {kind} id 1..255")


def check_seed(seed: int) -> None:
    if seed < 0:
        raise UserError(f"--seed {seed}: expected a whole number >= 0")


def run_handler(handler: Handler, args: argparse.Namespace) -> int:
    """The one error printer: a :class:`UserError` is ``mavdq: error: ...`` and exit 2,
    Ctrl-C is exit 130; anything else is a bug and keeps its traceback."""
    try:
        return int(handler(args))
    except UserError as exc:
        print(f"mavdq: error: {exc}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print("mavdq: interrupted", file=sys.stderr)
        return 130


def stop_on_signals() -> asyncio.Event:
    """An event that SIGINT and SIGTERM set, so a server (``sim``, ``relay``) stops
    cleanly, exit 0, either way. Call it on the running event loop."""
    import asyncio
    import signal

    stop = asyncio.Event()
    loop = asyncio.get_running_loop()
    for sig in (signal.SIGINT, signal.SIGTERM):
        with contextlib.suppress(NotImplementedError, RuntimeError):
            loop.add_signal_handler(sig, stop.set)
    return stop


# --- the console ---------------------------------------------------------------------------


def lasting_console(**options: Any) -> Console:
    """A rich console that goes quiet when its pipe or terminal goes away (``tee`` killed by
    the same Ctrl-C, an SSH session dropped), where rich's own exits with SystemExit: a
    flight must not stop half-way, unlanded and unreported, for want of a place to print."""
    return _lasting_console_class()(**options)


@functools.cache
def _lasting_console_class() -> type[Console]:
    from rich.console import Console

    class LastingConsole(Console):
        def on_broken_pipe(self) -> None:
            self.quiet = True
            silence(self.file)

    return LastingConsole


def silence(stream: IO[str]) -> None:
    """Point a dead stream's descriptor at /dev/null, so that whatever else writes to it
    (a log handler, the last error line) writes nowhere instead of failing."""
    with contextlib.suppress(OSError, ValueError, io.UnsupportedOperation):
        devnull = os.open(os.devnull, os.O_WRONLY)
        try:
            os.dup2(devnull, stream.fileno())
        finally:
            os.close(devnull)


def table_console() -> Console:
    """stdout, at least 140 columns wide: the go / no-go and analysis tables stay readable
    when piped."""
    from rich.console import Console

    console = Console()
    return console if console.width >= 140 else Console(width=140)


class ConsoleUi:
    """Status lines on stderr (a line equal to the one before is not repeated), a live
    progress line on a terminal, and nothing more. ``quiet``: no status, no progress.

    It never raises: a flight calls it from its failsafes and its landing, so a dead
    stderr (a closed terminal is EIO, not the broken pipe rich handles) makes it quiet."""

    def __init__(self, quiet: bool) -> None:
        self.console = lasting_console(stderr=True)
        self.quiet = quiet
        self._last_status = ""
        self._last_draw = 0.0
        self._live = self.console.is_terminal and not quiet

    def status(self, text: str) -> None:
        if self.quiet or text == self._last_status:
            return
        self._last_status = text
        try:
            self.console.print(f"[dim]{datetime.now():%H:%M:%S}[/dim] {text}", highlight=False)
        except OSError:
            self._gone()

    def _gone(self) -> None:
        self.quiet, self._live = True, False
        silence(self.console.file)

    def progress(
        self,
        mission_t: float,
        duration: float,
        phase: str,
        errors: tuple[float, float, float, float],
    ) -> None:
        if not self._live:
            return
        now = time.monotonic()
        if now - self._last_draw < 0.1:
            return
        self._last_draw = now
        ex, ey, ez, eyaw = errors
        line = (
            f"  {phase:<14} {mission_t:6.1f}/{duration:.0f} s   "
            f"e_x {ex:+.3f} m  e_y {ey:+.3f} m  e_z {ez:+.3f} m  e_ψ {eyaw:+.2f}°"
        )
        try:
            self.console.file.write("\r" + line[: self.console.width - 1])
            self.console.file.flush()
        except OSError:
            self._gone()

    def end_progress(self) -> None:
        if self._live:
            try:
                self.console.file.write("\n")
            except OSError:
                self._gone()
