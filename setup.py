"""Build hook: compile the plant's stepping kernel with mypyc, when that is possible.

Everything else about the package is declared in pyproject.toml. The kernel
(src/mavdq/sim/physics/kernel.py) is plain typed Python; compiled, the lockstep mock
steps its physics 3-4x faster (benchmarks/bench_plant.py). A build without mypyc
or without a C compiler still installs: the kernel then runs interpreted, with the
same results (mavdq.sim.physics.kernel_select). ``MAVDQ_NO_COMPILE=1`` skips the
compile on purpose.
"""

from __future__ import annotations

import hashlib
import os
import sys
from pathlib import Path
from typing import Any

from setuptools import setup
from setuptools.command.build_ext import build_ext

KERNEL = "src/mavdq/sim/physics/kernel.py"
KERNEL_MODULE = "mavdq.sim.physics.kernel"
BUILT_FROM = "kernel.sha256"  # beside the compiled module: the source it was built from
# No fused multiply-add: the compiled kernel must round exactly as Python does
# (GCC contracts a*b + c by default on aarch64).
STRICT_FLOATS = ["-ffp-contract=off"]


def _warn(why: object) -> None:
    print(f"warning: mavdq's physics kernel stays interpreted: {why}", file=sys.stderr)


class OptionalBuildExt(build_ext):
    """A failed compile leaves the kernel interpreted instead of failing the install.

    mypyc makes two extensions (the code, and the module that imports it): when one
    fails, neither is kept, so a half-built kernel can never be imported.
    """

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
                in_source = Path(KERNEL).with_name(built.name)  # an editable install's copy
                for path in (built, in_source, built.with_name(BUILT_FROM)):
                    path.unlink(missing_ok=True)
            Path(KERNEL).with_name(BUILT_FROM).unlink(missing_ok=True)

    def build_extension(self, ext: Any) -> None:
        if getattr(self, "_failed", False):
            return
        try:
            super().build_extension(ext)
        except Exception as exc:
            _warn(exc)
            self._failed = True
            return
        if ext.name == KERNEL_MODULE:
            # mavdq.sim.physics.kernel_select runs the compiled module only while the
            # source beside it is still the one it was compiled from.
            digest = hashlib.sha256(Path(KERNEL).read_bytes()).hexdigest() + "\n"
            Path(self.get_ext_fullpath(ext.name)).with_name(BUILT_FROM).write_text(digest)
            if self.inplace or getattr(self, "editable_mode", False):
                # an editable install copies the module into the source tree: so too this
                Path(KERNEL).with_name(BUILT_FROM).write_text(digest)


def _ext_modules() -> list[Any]:
    if os.environ.get("MAVDQ_NO_COMPILE"):
        return []
    try:
        from mypyc.build import mypycify
    except ImportError as exc:
        _warn(exc)
        return []
    try:
        # The kernel imports only ``math``: mypy need not (and, without the runtime
        # dependencies in the build environment, cannot) analyse the rest of mavdq.
        extensions = mypycify(["--follow-imports=skip", KERNEL], opt_level="3")
    except (Exception, SystemExit) as exc:  # mypy exits on a type error
        _warn(exc)
        return []
    for ext in extensions:
        ext.extra_compile_args = [*ext.extra_compile_args, *STRICT_FLOATS]
    return extensions


setup(ext_modules=_ext_modules(), cmdclass={"build_ext": OptionalBuildExt})
