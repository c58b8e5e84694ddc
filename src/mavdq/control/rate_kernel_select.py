"""Which rate tick the controller runs: the mypyc-compiled :mod:`.rate_kernel` when it is
current, else its source (the rule, and ``MAVDQ_INTERPRETED_KERNEL``: :mod:`mavdq.compiled`)."""

from __future__ import annotations

from pathlib import Path
from types import ModuleType
from typing import TYPE_CHECKING

from mavdq import compiled

_installed: ModuleType | None
try:
    from mavdq.control import rate_kernel as _installed
except ImportError as exc:  # a compiled module that cannot load: the source still can
    _installed = None
    _IMPORT_ERROR: ImportError | None = exc
else:
    _IMPORT_ERROR = None

SOURCE = Path(__file__).with_name("rate_kernel.py")


def load_source() -> ModuleType:
    """``rate_kernel.py`` executed as plain Python, whatever is installed beside it."""
    return compiled.load_source("mavdq.control._rate_kernel_source", SOURCE)


KERNEL, KERNEL_KIND = compiled.select(_installed, _IMPORT_ERROR, SOURCE, "rate tick")
"""The module in use, and how it runs (benchmarks print this)."""

__all__ = ["KERNEL", "KERNEL_KIND", "SOURCE", "ChannelCore", "RateTick", "load_source"]

if TYPE_CHECKING:
    from mavdq.control.rate_kernel import ChannelCore, RateTick
else:  # the classes of whichever module runs
    ChannelCore = KERNEL.ChannelCore
    RateTick = KERNEL.RateTick
