"""Which stepping kernel the plant runs: the mypyc-compiled one when it is current, else the source.

``pip install`` compiles :mod:`mavdq.sim.physics.kernel` with mypyc when it can (setup.py;
without a C compiler the install goes on and the kernel runs interpreted). Both do the
same IEEE operations in the same order, so the choice changes speed, never a result.

The interpreted source runs instead of the compiled module when

* ``MAVDQ_INTERPRETED_KERNEL`` is set (non-empty), for debugging and for the tests that
  compare the two, or
* ``kernel.py`` is no longer the source the compiled module was built from (an editable
  install whose source changed since; the build writes the source's SHA-256 beside the
  module as ``kernel.sha256``): a warning says so, and ``pip install -e .`` rebuilds it.
"""

from __future__ import annotations

import hashlib
import importlib.util
import os
import warnings
from collections.abc import Callable
from pathlib import Path
from types import ModuleType
from typing import Any

_installed: ModuleType | None
try:
    from mavdq.sim.physics import kernel as _installed
except ImportError as exc:  # a compiled module that cannot load: the source still can
    _installed = None
    _IMPORT_ERROR: ImportError | None = exc
else:
    _IMPORT_ERROR = None

SOURCE = Path(__file__).with_name("kernel.py")
BUILT_FROM = "kernel.sha256"  # written by setup.py beside the compiled module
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
    the ``kernel.py`` beside it. A compiled module without the record of its source
    counts as stale: nothing says it is this source's.
    """
    if installed.suffix == ".py":
        return "interpreted"
    if forced_interpreted:
        return "forced"
    if not source.exists():
        return "compiled"  # nothing to compare with, and nothing else to run
    record = installed.with_name(BUILT_FROM)
    digest = hashlib.sha256(source.read_bytes()).hexdigest()
    if not record.exists() or record.read_text().strip() != digest:
        return "stale"
    return "compiled"


_KINDS = {
    "compiled": "compiled (mypyc)",
    "interpreted": "interpreted",
    "forced": f"interpreted ({ENV_INTERPRETED} is set)",
    "stale": "interpreted (the compiled kernel was built from another kernel.py)",
}


def _select() -> tuple[ModuleType, str]:
    if _installed is None:
        warnings.warn(
            f"mavdq: the compiled physics kernel does not load ({_IMPORT_ERROR}); running "
            "the source interpreted (same results, slower). Reinstall to rebuild it.",
            RuntimeWarning,
            stacklevel=2,
        )
        return load_source(), "interpreted (the compiled kernel does not load)"
    choice = choose(Path(str(_installed.__file__)), SOURCE, bool(os.environ.get(ENV_INTERPRETED)))
    if choice == "stale":
        warnings.warn(
            f"mavdq: the compiled physics kernel was not built from {SOURCE}; running the "
            "source interpreted (same results, slower). Reinstall (pip install -e .) to rebuild.",
            RuntimeWarning,
            stacklevel=2,
        )
    module = _installed if choice in ("compiled", "interpreted") else load_source()
    return module, _KINDS[choice]


KERNEL, KERNEL_KIND = _select()
"""The kernel module in use, and how it runs (benchmarks print this)."""

run_steps: Callable[..., Any] = KERNEL.run_steps
RATE_MODE: int = KERNEL.RATE_MODE
ATTITUDE_MODE: int = KERNEL.ATTITUDE_MODE
TORQUE_MODE: int = KERNEL.TORQUE_MODE
clamp01: Callable[[float], float] = KERNEL.clamp01
"""The kernel's own names, from whichever kernel runs (the plant uses them too)."""
