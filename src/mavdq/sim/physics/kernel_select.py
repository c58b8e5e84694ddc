"""Which stepping kernel the plant runs: the mypyc-compiled one when it is current, else the
source (the rule, and ``MAVDQ_INTERPRETED_KERNEL``: :mod:`mavdq.compiled`)."""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path
from types import ModuleType
from typing import Any

from mavdq import compiled
from mavdq.compiled import ENV_INTERPRETED, choose

SOURCE = Path(__file__).with_name("kernel.py")
_PRIVATE = "mavdq.sim.physics._kernel_source"
__all__ = ["ENV_INTERPRETED", "KERNEL", "KERNEL_KIND", "SOURCE", "choose", "load_source"]


def load_source() -> ModuleType:
    """``kernel.py`` executed as plain Python, whatever is installed beside it."""
    return compiled.load_source(_PRIVATE, SOURCE)


KERNEL, KERNEL_KIND = compiled.load("mavdq.sim.physics.kernel", SOURCE, "physics kernel", _PRIVATE)
"""The kernel module in use, and how it runs (benchmarks print this)."""

run_steps: Callable[..., Any] = KERNEL.run_steps
RATE_MODE: int = KERNEL.RATE_MODE
ATTITUDE_MODE: int = KERNEL.ATTITUDE_MODE
TORQUE_MODE: int = KERNEL.TORQUE_MODE
clamp01: Callable[[float], float] = KERNEL.clamp01
"""The kernel's own names, from whichever kernel runs (the plant uses them too)."""
