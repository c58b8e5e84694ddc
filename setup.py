"""Build hooks: ship the default configs and missions, and compile mavdq's kernels with
mypyc when that is possible.

The top-level ``configs/*.yaml`` and ``missions/*.yaml`` stay their one source: a wheel
gets a copy of each inside the package, as ``mavdq/data/{configs,missions}/``, which
mavdq finds through importlib.resources (mavdq.config.loader.resolve_path); an editable
install finds them in the checkout instead.

Everything else about the package is declared in pyproject.toml. The kernels are plain
typed Python: compiled, the lockstep mock steps its physics 3-4x faster
(src/mavdq/sim/physics/kernel.py, benchmarks/bench_plant.py) and the controller's rate
tick, the geofence's check and the estimate guard answer an ATTITUDE sooner
(src/mavdq/control/rate_kernel.py, src/mavdq/service/fence_kernel.py,
src/mavdq/service/estimate_kernel.py, benchmarks/bench_wire_latency.py). A build without mypyc
or without a C compiler still installs: the kernels then run interpreted, with the same
results (mavdq.compiled).
``MAVDQ_NO_COMPILE=1`` skips the compile on purpose.
"""

from __future__ import annotations

import hashlib
import os
import shutil
import sys
from pathlib import Path
from typing import Any

from setuptools import setup
from setuptools.command.build_ext import build_ext
from setuptools.command.build_py import build_py

KERNELS = {
    "mavdq.sim.physics.kernel": "src/mavdq/sim/physics/kernel.py",
    "mavdq.control.rate_kernel": "src/mavdq/control/rate_kernel.py",
    "mavdq.service.fence_kernel": "src/mavdq/service/fence_kernel.py",
    "mavdq.service.estimate_kernel": "src/mavdq/service/estimate_kernel.py",
}
"""module -> source, longest compile first; beside each compiled module, <stem>.sha256 is
the source it was built from"""
# No fused multiply-add: the compiled kernel must round exactly as Python does
# (GCC contracts a*b + c by default on aarch64).
STRICT_FLOATS = ["-ffp-contract=off"]
SHIPPED = ("configs", "missions")  # top-level folders copied to mavdq/data/ in a wheel


def _warn(why: object) -> None:
    print(f"warning: mavdq's kernels stay interpreted: {why}", file=sys.stderr)


def _built_from(source: str) -> Path:
    """The build record beside ``source`` (mavdq.compiled.built_from names it alike)."""
    return Path(source).with_name(f"{Path(source).stem}.sha256")


class OptionalBuildExt(build_ext):
    """A failed compile leaves the kernels interpreted instead of failing the install.

    mypyc makes two extensions per kernel (the code, and the module that imports it):
    when one fails, none is kept, so a half-built kernel can never be imported.
    """

    def finalize_options(self) -> None:
        super().finalize_options()
        if not self.parallel:
            # One extension per core at a time: each kernel compiles mypyc's runtime with
            # it, so the first three took 19 s one after the other and 10-11 s on two
            # cores (with the estimate guard's, an editable install takes 20 s there).
            self.parallel = True

    def run(self) -> None:
        self._failed = False
        try:
            super().run()
        except Exception as exc:  # any compiler or toolchain failure
            _warn(exc)
            self._failed = True
        if self._failed:
            for ext in self.extensions:
                built = Path(self.get_ext_fullpath(ext.name))
                in_source = Path("src", *ext.name.split(".")).with_name(built.name)  # editable
                for path in (built, in_source):
                    path.unlink(missing_ok=True)
            for module, source in KERNELS.items():
                record = _built_from(source)
                Path(self.get_ext_fullpath(module)).with_name(record.name).unlink(missing_ok=True)
                record.unlink(missing_ok=True)

    def build_extension(self, ext: Any) -> None:
        if getattr(self, "_failed", False):
            return
        try:
            super().build_extension(ext)
        except Exception as exc:
            _warn(exc)
            self._failed = True
            return
        source = KERNELS.get(ext.name)
        if source is not None:
            # mavdq.compiled runs the compiled module only while the source beside it is
            # still the one it was compiled from.
            digest = hashlib.sha256(Path(source).read_bytes()).hexdigest() + "\n"
            record = _built_from(source).name
            Path(self.get_ext_fullpath(ext.name)).with_name(record).write_text(digest)
            if self.inplace or getattr(self, "editable_mode", False):
                # an editable install copies the module into the source tree: so too this
                _built_from(source).write_text(digest)


class BuildPyWithData(build_py):
    """Copies ``configs/*.yaml`` and ``missions/*.yaml`` into the built package.

    Not in an editable install (there mavdq reads the checkout's own folders). A source
    tree without them (a Docker stage that copies only ``src/``) builds a package without
    them, with a warning: mavdq then needs the files beside it, as it did before.
    """

    def run(self) -> None:
        super().run()
        if getattr(self, "editable_mode", False):
            return
        for kind in SHIPPED:
            target = Path(self.build_lib, "mavdq", "data", kind)
            shutil.rmtree(target, ignore_errors=True)  # no stale copy of a deleted file
            sources = sorted(Path(kind).glob("*.yaml"))
            if not sources:
                print(f"warning: no {kind}/*.yaml to ship inside the package", file=sys.stderr)
                continue
            target.mkdir(parents=True)
            for source in sources:
                self.copy_file(str(source), str(target / source.name))


def _ext_modules() -> list[Any]:
    if os.environ.get("MAVDQ_NO_COMPILE"):
        return []
    try:
        from mypyc.build import mypycify
    except ImportError as exc:
        _warn(exc)
        return []
    try:
        # The kernels import only the standard library: mypy need not (and, without the
        # runtime dependencies in the build environment, cannot) analyse the rest of
        # mavdq. Each is its own group: one shared library per kernel, as if alone.
        extensions = mypycify(
            ["--follow-imports=skip", *KERNELS.values()], opt_level="3", separate=True
        )
    except (Exception, SystemExit) as exc:  # mypy exits on a type error
        _warn(exc)
        return []
    for ext in extensions:
        ext.extra_compile_args = [*ext.extra_compile_args, *STRICT_FLOATS]
    return sorted(extensions, key=_compile_order)


def _compile_order(ext: Any) -> tuple[bool, int]:
    """The kernels' code in the order of KERNELS, then the small modules that import it.

    The build hands the extensions to one thread per core in list order, and mypyc lists
    them by module name: the physics kernel (10-11 s of C, where the rate kernel takes 6-7
    and the fence's 4-5) came last, and on two cores the install waited about 3 s for it
    alone."""
    module = ext.name.removesuffix("__mypyc")
    order = list(KERNELS)
    return module == ext.name, order.index(module) if module in order else len(order)


setup(
    ext_modules=_ext_modules(),
    cmdclass={"build_ext": OptionalBuildExt, "build_py": BuildPyWithData},
)
