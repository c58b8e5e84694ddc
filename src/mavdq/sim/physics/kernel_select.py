"""Which stepping kernel the plant runs: the mypyc-compiled one when it is current, else the source.

``pip install`` compiles :mod:`mavdq.sim.physics.kernel` with mypyc when it can (setup.py;
without a C compiler the install goes on and the kernel runs interpreted). Both do the
same IEEE operations in the same order, so the choice changes speed, never a result.

The interpreted source runs instead of the compiled module when

* ``MAVDQ_INTERPRETED_KERNEL`` is set (non-empty), for debugging and for the tests that
  compare the two, or
* the compiled module is older than ``kernel.py`` (an editable install whose source
  changed since it was built): a warning says so, and ``pip install -e .`` rebuilds it.
"""

from __future__ import annotations

import importlib.util
import os
import warnings
from collections.abc import Callable
from pathlib import Path
from types import ModuleType
from typing import Any

from mavdq.sim.physics import kernel as _installed

SOURCE = Path(_installed.__file__).with_name("kernel.py")
ENV_INTERPRETED = "MAVDQ_INTERPRETED_KERNEL"


def load_source() -> ModuleType:
    """``kernel.py`` executed as plain Python, whatever is installed beside it."""
    spec = importlib.util.spec_from_file_location("mavdq.sim.physics._kernel_source", SOURCE)
    if spec is None or spec.loader is None:  # pragma: no cover - the file ships with mavdq
        raise ImportError(f"cannot load {SOURCE}")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def choose(installed: Path, source: Path, forced_interpreted: bool) -> str:
    """``"compiled"``, ``"interpreted"``, ``"forced"`` or ``"stale"``: what should run.

    ``installed`` is the file the import system found for the kernel module; ``source``
    the ``kernel.py`` beside it.
    """
    if installed.suffix == ".py":
        return "interpreted"
    if forced_interpreted:
        return "forced"
    if source.exists() and source.stat().st_mtime > installed.stat().st_mtime:
        return "stale"
    return "compiled"


_KINDS = {
    "compiled": "compiled (mypyc)",
    "interpreted": "interpreted",
    "forced": f"interpreted ({ENV_INTERPRETED} is set)",
    "stale": "interpreted (the compiled kernel is older than kernel.py)",
}


def _select() -> tuple[ModuleType, str]:
    choice = choose(Path(str(_installed.__file__)), SOURCE, bool(os.environ.get(ENV_INTERPRETED)))
    if choice == "stale":
        warnings.warn(
            f"mavdq: the compiled physics kernel is older than {SOURCE}; running the source "
            "interpreted (same results, slower). Reinstall (pip install -e .) to rebuild it.",
            RuntimeWarning,
            stacklevel=2,
        )
    module = _installed if choice in ("compiled", "interpreted") else load_source()
    return module, _KINDS[choice]


KERNEL, KERNEL_KIND = _select()
"""The kernel module in use, and how it runs (benchmarks print this)."""

run_steps: Callable[..., Any] = KERNEL.run_steps
