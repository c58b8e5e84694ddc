"""The ``mavdq`` command line: one sub-command per module of this package.

Building the parser imports only these modules, which import nothing heavy (numpy,
scipy, pydantic, pymavlink, rich): their handlers do, so ``mavdq --help`` starts in a
few tens of milliseconds. A command module that fails to import fails ``mavdq`` itself.
"""

from __future__ import annotations

import argparse
import importlib
import os
import sys
from collections.abc import Mapping, Sequence
from typing import Any, NoReturn

from mavdq.cli.common import run_handler

COMMANDS = ("fly", "preflight", "analyze", "sim", "relay", "compare", "report", "identify", "tune")
"""Each is ``mavdq.cli.<name>`` with ``register(subparsers)``, which adds the sub-command
with ``set_defaults(handler=run)``; a handler returns the process exit code."""


class _Parser(argparse.ArgumentParser):
    """argparse, but a mistake is one line naming it (no usage block), exit 2."""

    commands: Mapping[str, argparse.ArgumentParser]
    """the top-level parser's sub-command parsers, by name"""

    def error(self, message: str) -> NoReturn:
        self.exit(2, f"{self.prog}: error: {message} (see '{self.prog} --help')\n")


class _Version(argparse.Action):
    """``--version``: read from the installed metadata only when asked (it costs an import
    of importlib.metadata that --help need not pay)."""

    def __init__(self, option_strings: Sequence[str], dest: str, **kwargs: Any) -> None:
        super().__init__(option_strings, dest, nargs=0, help="print mavdq's version and exit")

    def __call__(self, parser: argparse.ArgumentParser, *args: Any) -> NoReturn:
        from importlib.metadata import version

        print(f"mavdq {version('mavdq')}")  # on stdout, as argparse's own version action
        parser.exit(0)


def build_parser() -> _Parser:
    # Sub-command parsers are made by the same class (argparse's parser_class default).
    parser = _Parser(
        prog="mavdq",
        description="MAVLink offboard flight controller (decoupled robust control of a quadrotor).",
    )
    parser.add_argument("--version", action=_Version)
    subparsers = parser.add_subparsers(dest="command", required=True, metavar="COMMAND")
    for name in COMMANDS:
        importlib.import_module(f"mavdq.cli.{name}").register(subparsers)
    parser.commands = subparsers.choices
    return parser


SINGLE_THREAD_BLAS = {"OPENBLAS_NUM_THREADS": "1"}
"""Set before numpy loads, unless the user set them: every matrix mavdq multiplies is a
channel's or a loop's (at most about 20×20), where OpenBLAS's worker threads cost more
than they give. They spin after each call: a lockstep ``mavdq fly hover`` took 2.2 CPU-s
with them and 1.8 without, ``mavdq tune`` 4.7 and 3.0, and a campaign's worker
processes would share every core with them."""


def use_single_thread_blas() -> None:
    """:data:`SINGLE_THREAD_BLAS` into the environment, where the user has not set them:
    call it before numpy loads (here, in the tests' conftest, in the benchmarks)."""
    for name, value in SINGLE_THREAD_BLAS.items():
        os.environ.setdefault(name, value)


def main(argv: Sequence[str] | None = None) -> int:
    use_single_thread_blas()  # a command's handler imports numpy, not this module
    parser = build_parser()
    given = list(sys.argv[1:] if argv is None else argv)
    args, extra = parser.parse_known_args(given)
    if extra:  # named by the parser whose --help lists the options where they were given
        before_command = given.index(extra[0]) < given.index(args.command)
        named = parser if before_command else parser.commands[args.command]
        named.error(f"unrecognized arguments: {' '.join(extra)}")
    return run_handler(args.handler, args)
