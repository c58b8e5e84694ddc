"""Which stepping kernel runs: compiled when current, the source otherwise, never a stale one."""

from __future__ import annotations

import os
from collections.abc import Callable
from pathlib import Path

import pytest

from mavdq.sim.physics import MockConfig, Plant, kernel_select
from mavdq.sim.physics.kernel_select import choose


def _files(tmp_path: Path, built_age_s: float) -> tuple[Path, Path]:
    source = tmp_path / "kernel.py"
    built = tmp_path / "kernel.cpython-311-x86_64-linux-gnu.so"
    source.write_text("# source\n")
    built.write_bytes(b"\x7fELF")
    now = source.stat().st_mtime
    os.utime(built, (now - built_age_s, now - built_age_s))
    return built, source


def test_a_compiled_kernel_built_after_its_source_runs(tmp_path: Path) -> None:
    built, source = _files(tmp_path, built_age_s=-60.0)  # built a minute after the edit
    assert choose(built, source, forced_interpreted=False) == "compiled"


def test_a_compiled_kernel_older_than_its_source_is_not_run(tmp_path: Path) -> None:
    built, source = _files(tmp_path, built_age_s=60.0)  # the source changed since the build
    assert choose(built, source, forced_interpreted=False) == "stale"


def test_the_environment_can_force_the_source(tmp_path: Path) -> None:
    built, source = _files(tmp_path, built_age_s=-60.0)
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
