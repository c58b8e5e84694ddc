"""matplotlib, imported on first use: ``Agg`` (files only) unless a window is wanted
and this machine has a display to open it on."""

from __future__ import annotations

import os
import sys
from pathlib import Path
from typing import TYPE_CHECKING, Any

from mavdq.errors import UserError

if TYPE_CHECKING:
    from matplotlib.figure import Figure

PHASE_COLOURS = ("#dbe9f6", "#fde9d9", "#e2f0d9", "#ece2f3", "#fff2cc", "#dcefef")
"""light fills for the phases, in turn"""
LINE = {"estimate": "C0", "truth": "C3", "reference": "black"}
DPI = 120


def has_display() -> bool:
    """Somewhere a window can open: always on macOS and Windows, with X or Wayland on
    Linux and the other Unixes."""
    if sys.platform in ("darwin", "win32"):
        return True
    return bool(os.environ.get("DISPLAY") or os.environ.get("WAYLAND_DISPLAY"))


def pyplot(show: bool) -> Any:
    """``matplotlib.pyplot``, on ``Agg`` unless ``show`` and a display (an interactive
    backend of matplotlib's choosing then)."""
    try:
        import matplotlib
    except ImportError:
        raise UserError("mavdq report needs matplotlib: pip install 'mavdq[plot]'") from None
    if not (show and has_display()):
        matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def save(figure: Figure, path: Path) -> Path:
    """Write ``figure`` as a PNG; its path."""
    figure.savefig(path, dpi=DPI)
    return path
