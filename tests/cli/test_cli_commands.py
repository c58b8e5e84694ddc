"""The ``mavdq`` command line as a whole: every command registers, none is skipped, the
parser is built without the heavy libraries, and the names --help shows are the ones
the code behind it uses."""

from __future__ import annotations

import argparse
import errno
import io
import os
import subprocess
import sys
from importlib.metadata import version
from pathlib import Path

import pytest

from mavdq import cli
from mavdq.cli import COMMANDS, build_parser, main
from mavdq.cli.common import AUTOPILOTS, ConsoleUi, run_handler
from mavdq.errors import UserError

HEAVY = ("numpy", "scipy", "pydantic", "pymavlink", "mavsdk", "rich", "yaml", "asyncio")
LINK_OPTIONS = ("--connect", "--baud", "--sysid", "--autopilot", "--signing-key")


def _subcommands(parser: argparse.ArgumentParser) -> dict[str, argparse.ArgumentParser]:
    action = next(a for a in parser._actions if isinstance(a, argparse._SubParsersAction))
    return dict(action.choices)


def _options(parser: argparse.ArgumentParser) -> dict[str, argparse.Action]:
    return {flag: a for a in parser._actions for flag in a.option_strings}


def test_every_command_in_the_list_imports_and_registers_with_a_handler() -> None:
    commands = _subcommands(build_parser())
    assert sorted(commands) == sorted(COMMANDS)
    for name, parser in commands.items():
        assert callable(parser.get_default("handler")), name


def test_a_command_module_that_fails_to_import_fails_mavdq_instead_of_vanishing(
    monkeypatch: pytest.MonkeyPatch,
) -> None:
    monkeypatch.setattr(cli, "COMMANDS", (*COMMANDS, "no_such_command"))
    with pytest.raises(ModuleNotFoundError, match=r"mavdq\.cli\.no_such_command"):
        build_parser()


@pytest.mark.realtime  # a subprocess: a fresh interpreter is the only clean import table
def test_building_the_parser_imports_none_of_the_heavy_libraries() -> None:
    probe = (
        "import sys; from mavdq.cli import build_parser; build_parser(); "
        f"print(' '.join(m for m in {HEAVY!r} if m in sys.modules))"
    )
    proc = subprocess.run(
        [sys.executable, "-c", probe], capture_output=True, text=True, timeout=60, check=True
    )
    assert proc.stdout.strip() == ""


def test_version_prints_the_installed_version(capsys: pytest.CaptureFixture[str]) -> None:
    with pytest.raises(SystemExit) as exit_:
        main(["--version"])
    assert exit_.value.code == 0
    assert capsys.readouterr().out == f"mavdq {version('mavdq')}\n"


@pytest.mark.parametrize("given", [None, "4"])
def test_a_command_runs_numpys_blas_on_one_thread_unless_told_otherwise(
    monkeypatch: pytest.MonkeyPatch, given: str | None
) -> None:
    if given is None:
        monkeypatch.delenv("OPENBLAS_NUM_THREADS", raising=False)
    else:
        monkeypatch.setenv("OPENBLAS_NUM_THREADS", given)
    with pytest.raises(SystemExit):
        main(["--version"])
    assert os.environ["OPENBLAS_NUM_THREADS"] == (given or "1")


def test_fly_and_preflight_share_the_link_options() -> None:
    commands = _subcommands(build_parser())
    fly, preflight = _options(commands["fly"]), _options(commands["preflight"])
    for flag in LINK_OPTIONS:
        assert fly[flag].choices == preflight[flag].choices, flag
        assert fly[flag].type == preflight[flag].type, flag
    assert not fly["--connect"].required and preflight["--connect"].required
    assert _options(commands["sim"])["--autopilot"].choices == AUTOPILOTS


def test_the_autopilot_names_are_those_of_the_link_profiles_and_the_mock() -> None:
    from mavdq.link.profiles import PROFILES
    from mavdq.sim.autopilot import FLAVOURS

    assert AUTOPILOTS == tuple(PROFILES) == tuple(FLAVOURS)


def test_the_controller_names_are_those_of_the_registry() -> None:
    from mavdq.control.names import CONTROLLER_NAMES, DEFAULT_CONTROLLER
    from mavdq.control.registry import CONTROLLERS

    assert set(CONTROLLER_NAMES) == set(CONTROLLERS)
    assert DEFAULT_CONTROLLER in CONTROLLERS
    fly = _options(_subcommands(build_parser())["fly"])["--controller"]
    assert sorted(fly.choices) == sorted(CONTROLLERS) and fly.default == DEFAULT_CONTROLLER


def test_the_default_files_help_names_are_the_ones_the_loaders_use() -> None:
    from mavdq.cli import preflight, sim
    from mavdq.preflight.settings import DEFAULT_SETTINGS_PATH
    from mavdq.sim.autopilot import DEFAULT_PLANT_CONFIG_PATH
    from mavdq.sim.autopilot.config import DEFAULT_CONFIG_PATH

    assert Path(sim.PLANT_CONFIG) == DEFAULT_PLANT_CONFIG_PATH
    assert Path(sim.AUTOPILOT_CONFIG) == DEFAULT_CONFIG_PATH
    assert Path(preflight.SETTINGS) == DEFAULT_SETTINGS_PATH


def test_the_error_printer_gives_one_line_and_exit_2_for_a_user_error(
    capsys: pytest.CaptureFixture[str],
) -> None:
    def bad(args: argparse.Namespace) -> int:
        raise UserError("--thing 3: expected 1..2")

    assert run_handler(bad, argparse.Namespace()) == 2
    assert capsys.readouterr().err == "mavdq: error: --thing 3: expected 1..2\n"


def test_the_error_printer_gives_exit_130_for_ctrl_c(capsys: pytest.CaptureFixture[str]) -> None:
    def interrupted(args: argparse.Namespace) -> int:
        raise KeyboardInterrupt

    assert run_handler(interrupted, argparse.Namespace()) == 130
    assert capsys.readouterr().err == "mavdq: interrupted\n"


def test_a_bug_keeps_its_traceback() -> None:
    def broken(args: argparse.Namespace) -> int:
        raise ZeroDivisionError

    with pytest.raises(ZeroDivisionError):
        run_handler(broken, argparse.Namespace())


class _GoneStream(io.StringIO):
    """A stderr whose reader is gone: every write fails as ``error`` says."""

    def __init__(self, error: OSError) -> None:
        super().__init__()
        self.error = error
        self.tried = 0

    def write(self, text: str) -> int:
        self.tried += 1
        raise self.error


@pytest.mark.parametrize(
    "error",
    [BrokenPipeError(errno.EPIPE, "Broken pipe"), OSError(errno.EIO, "Input/output error")],
    ids=["pipe", "terminal"],
)
def test_the_flights_status_lines_go_quiet_on_a_dead_stderr(error: OSError) -> None:
    """A flight prints from its failsafes and its landing: a broken pipe (rich's own
    handling exits) or a closed terminal (EIO) must end the printing, not the flight."""
    ui = ConsoleUi(quiet=False)
    gone = _GoneStream(error)
    ui.console.file = gone
    ui.status("SIGINT: holding, then landing")
    ui.status("landing")
    ui.progress(1.0, 25.0, "hover", (0.0, 0.0, 0.0, 0.0))
    ui.end_progress()
    assert gone.tried >= 1  # it did try, and nothing raised
