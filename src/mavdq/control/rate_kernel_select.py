"""Which rate tick the controller runs: the mypyc-compiled :mod:`.rate_kernel` when it is
current, else its source (the rule, and ``MAVDQ_INTERPRETED_KERNEL``: :mod:`mavdq.compiled`)."""

from __future__ import annotations

from pathlib import Path
from types import ModuleType
from typing import TYPE_CHECKING

from mavdq import compiled

SOURCE = Path(__file__).with_name("rate_kernel.py")
_PRIVATE = "mavdq.control._rate_kernel_source"


def load_source() -> ModuleType:
    """``rate_kernel.py`` executed as plain Python, whatever is installed beside it."""
    return compiled.load_source(_PRIVATE, SOURCE)


KERNEL, KERNEL_KIND = compiled.load("mavdq.control.rate_kernel", SOURCE, "rate tick", _PRIVATE)
"""The module in use, and how it runs (benchmarks print this)."""

__all__ = ["KERNEL", "KERNEL_KIND", "SOURCE", "ChannelCore", "RateTick", "load_source"]

if TYPE_CHECKING:
    from mavdq.control.rate_kernel import ChannelCore, RateTick
else:  # the classes of whichever module runs
    ChannelCore = KERNEL.ChannelCore
    RateTick = KERNEL.RateTick
