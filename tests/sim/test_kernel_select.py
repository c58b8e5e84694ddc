"""Which stepping kernel runs: compiled when current, the source otherwise, never a stale one."""

from __future__ import annotations

import hashlib
import os
import subprocess
import sys
from collections.abc import Callable
from pathlib import Path

import pytest

from mavdq.sim.physics import MockConfig, Plant, kernel_select
from mavdq.sim.physics.kernel_select import choose


def _files(tmp_path: Path, record: str | None) -> tuple[Path, Path]:
    """A source, a "compiled module" beside it, and its build record (None: no record)."""
    source = tmp_path / "kernel.py"
    built = tmp_path / "kernel.cpython-311-x86_64-linux-gnu.so"
    source.write_text("# source\n")
    built.write_bytes(b"\x7fELF")
    if record is not None:
        (tmp_path / "kernel.sha256").write_text(record + "\n")
    return built, source


def _digest(text: str) -> str:
    return hashlib.sha256(text.encode()).hexdigest()


def test_a_compiled_kernel_built_from_its_source_runs(tmp_path: Path) -> None:
    built, source = _files(tmp_path, record=_digest("# source\n"))
    assert choose(built, source, forced_interpreted=False) == "compiled"


def test_a_compiled_kernel_of_another_source_is_not_run(tmp_path: Path) -> None:
    built, source = _files(tmp_path, record=_digest("# the source before an edit\n"))
    assert choose(built, source, forced_interpreted=False) == "stale"
    bare = tmp_path / "no-record"
    bare.mkdir()
    built, source = _files(bare, record=None)  # no record: nothing vouches for it
    assert choose(built, source, forced_interpreted=False) == "stale"


def test_the_environment_can_force_the_source(tmp_path: Path) -> None:
    built, source = _files(tmp_path, record=_digest("# source\n"))
    assert choose(built, source, forced_interpreted=True) == "forced"
    assert choose(source, source, forced_interpreted=False) == "interpreted"  # nothing built


def test_the_source_loads_as_plain_python() -> None:
    module = kernel_select.load_source()
    assert str(module.__file__).endswith("kernel.py")
    assert module.run_steps is not kernel_select.KERNEL.run_steps


@pytest.mark.skipif(
    not os.environ.get("MAVDQ_EXPECT_COMPILED_KERNEL"),
    reason="only where the build is known to compile (.ci/run sets MAVDQ_EXPECT_COMPILED_KERNEL)",
)
def test_the_build_compiled_the_kernel() -> None:
    assert kernel_select.KERNEL_KIND == "compiled (mypyc)", kernel_select.KERNEL_KIND


@pytest.mark.parametrize("kernel", ["installed", "source"])
def test_ints_where_floats_belong_step_as_python_would(
    mock_config: Callable[[str], MockConfig], kernel: str
) -> None:
    """Callers may pass ints and truthy ints; the compiled kernel takes exactly floats and bools."""
    module = kernel_select.KERNEL if kernel == "installed" else kernel_select.load_source()
    run = module.run_steps
    plants = [Plant(mock_config("calm"), seed=1, kernel=run), Plant(mock_config("calm"), seed=1)]
    plants[0].reset((0, 0, -10), airborne=True)  # ints
    plants[0].set_armed(1)  # type: ignore[arg-type]
    plants[0].set_angle_boost(0)  # type: ignore[arg-type]
    plants[0].set_rate_setpoint((0, 0, 0), 1)
    plants[1].reset((0.0, 0.0, -10.0), airborne=True)
    plants[1].set_armed(True)
    plants[1].set_angle_boost(False)
    plants[1].set_rate_setpoint((0.0, 0.0, 0.0), 1.0)
    for p in plants:
        p.step(0.5)
    assert plants[0].true_state() == plants[1].true_state()
    assert plants[0].true_state().position_ned[2] < -10.5  # full thrust: it climbed


BROKEN_BUILD = """
import sys
import warnings
from importlib.abc import MetaPathFinder


class Broken(MetaPathFinder):  # a compiled kernel whose shared library does not load
    def find_spec(self, name, path=None, target=None):
        if name == "mavdq.sim.physics.kernel":
            raise ImportError("kernel__mypyc: cannot open shared object file")
        return None


sys.meta_path.insert(0, Broken())
with warnings.catch_warnings(record=True) as caught:
    warnings.simplefilter("always")
    from mavdq.sim.physics import kernel_select
    from mavdq.sim.physics.plant import Plant
print(kernel_select.KERNEL_KIND)
print(any("does not load" in str(w.message) for w in caught))
"""


@pytest.mark.realtime
def test_a_compiled_kernel_that_does_not_load_falls_back_to_the_source() -> None:
    proc = subprocess.run(
        [sys.executable, "-c", BROKEN_BUILD], capture_output=True, text=True, timeout=60
    )
    assert proc.returncode == 0, proc.stderr
    lines = proc.stdout.strip().splitlines()
    assert lines == ["interpreted (the compiled physics kernel does not load)", "True"], proc.stdout
