"""Which estimate guard runs: the mypyc-compiled :mod:`.estimate_kernel` when it is current,
else its source (the rule, and ``MAVDQ_INTERPRETED_KERNEL``: :mod:`mavdq.compiled`).

The guard itself, and the equations it holds to, are in :mod:`.estimate_kernel`; the state
assembly (:mod:`.state`) builds one from the config's ``estimate:`` section.
"""

from __future__ import annotations

from pathlib import Path
from types import ModuleType
from typing import TYPE_CHECKING

from mavdq import compiled

SOURCE = Path(__file__).with_name("estimate_kernel.py")
_PRIVATE = "mavdq.service._estimate_kernel_source"


def load_source() -> ModuleType:
    """``estimate_kernel.py`` executed as plain Python, whatever is installed beside it."""
    return compiled.load_source(_PRIVATE, SOURCE)


KERNEL, KERNEL_KIND = compiled.load(
    "mavdq.service.estimate_kernel", SOURCE, "estimate guard", _PRIVATE
)
"""The module in use, and how it runs (benchmarks print this)."""

__all__ = [
    "KERNEL",
    "KERNEL_KIND",
    "SOURCE",
    "EstimateConditioner",
    "EstimateReset",
    "Values",
    "load_source",
]

if TYPE_CHECKING:
    from mavdq.service.estimate_kernel import EstimateConditioner, EstimateReset, Values
else:  # the names of whichever module runs (nothing imports the compiled one before this)
    EstimateConditioner = KERNEL.EstimateConditioner
    EstimateReset = KERNEL.EstimateReset
    Values = KERNEL.Values
