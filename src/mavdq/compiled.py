"""Which form of a compiled module runs: the mypyc build when it is current, else its source.

``pip install`` compiles mavdq's kernels with mypyc when it can (setup.py): the plant's
stepping kernel (:mod:`mavdq.sim.physics.kernel`), the controller's rate tick
(:mod:`mavdq.control.rate_kernel`), the geofence's quick check
(:mod:`mavdq.service.fence_kernel`) and the estimate guard
(:mod:`mavdq.service.estimate_kernel`). Each is plain typed Python that does the same IEEE
operations in the same order compiled or not, so the choice changes speed, never a result.

The interpreted source runs instead of the compiled module when

* ``MAVDQ_INTERPRETED_KERNEL`` is set (non-empty), for debugging and for the tests that
  compare the two, or
* the source is no longer the one the compiled module was built from (an editable install
  whose source changed since; the build writes the source's SHA-256 beside the module as
  ``<name>.sha256``): a warning says so, and ``pip install -e .`` rebuilds it.
"""

from __future__ import annotations

import hashlib
import importlib
import importlib.util
import os
import sys
import warnings
from pathlib import Path
from types import ModuleType

ENV_INTERPRETED = "MAVDQ_INTERPRETED_KERNEL"


def built_from(source: Path) -> str:
    """The build record's file name beside a compiled ``source`` (setup.py writes it)."""
    return f"{source.stem}.sha256"


def load_source(name: str, source: Path) -> ModuleType:
    """``source`` executed as plain Python under ``name``, whatever is installed beside it.

    Registered in ``sys.modules`` under ``name`` as an import would be (the importlib
    recipe): a dataclass's annotations are looked up in its module there.
    """
    spec = importlib.util.spec_from_file_location(name, source)
    if spec is None or spec.loader is None:  # pragma: no cover - the file ships with mavdq
        raise ImportError(f"cannot load {source}")
    module = importlib.util.module_from_spec(spec)
    sys.modules[name] = module
    try:
        spec.loader.exec_module(module)
    except BaseException:
        del sys.modules[name]
        raise
    return module


def choose(installed: Path, source: Path, forced_interpreted: bool) -> str:
    """``"compiled"``, ``"interpreted"``, ``"forced"`` or ``"stale"``: what should run.

    ``installed`` is the file the import system found for the module; ``source`` the
    ``.py`` beside it. A compiled module without the record of its source counts as stale:
    nothing says it is this source's.
    """
    if installed.suffix == ".py":
        return "interpreted"
    if forced_interpreted:
        return "forced"
    if not source.exists():
        return "compiled"  # nothing to compare with, and nothing else to run
    record = installed.with_name(built_from(source))
    digest = hashlib.sha256(source.read_bytes()).hexdigest()
    if not record.exists() or record.read_text().strip() != digest:
        return "stale"
    return "compiled"


def load(module: str, source: Path, what: str, private: str) -> tuple[ModuleType, str]:
    """The module to run for ``module`` (its source ``source``) and how it runs; ``what``
    names it in the warnings ("physics kernel"), ``private`` is the name the source runs
    under when it is not the module itself."""
    try:
        installed = importlib.import_module(module)
    except ImportError as exc:  # a compiled module that cannot load: the source still can
        warnings.warn(
            f"mavdq: the compiled {what} does not load ({exc}); running the source "
            "interpreted (same results, slower). Reinstall to rebuild it.",
            RuntimeWarning,
            stacklevel=2,
        )
        return load_source(private, source), f"interpreted (the compiled {what} does not load)"
    choice = choose(Path(str(installed.__file__)), source, bool(os.environ.get(ENV_INTERPRETED)))
    if choice == "stale":
        warnings.warn(
            f"mavdq: the compiled {what} was not built from {source}; running the source "
            "interpreted (same results, slower). Reinstall (pip install -e .) to rebuild.",
            RuntimeWarning,
            stacklevel=2,
        )
    kinds = {
        "compiled": "compiled (mypyc)",
        "interpreted": "interpreted",
        "forced": f"interpreted ({ENV_INTERPRETED} is set)",
        "stale": f"interpreted (the compiled {what} was built from another {source.name})",
    }
    running = installed if choice in ("compiled", "interpreted") else load_source(private, source)
    return running, kinds[choice]
