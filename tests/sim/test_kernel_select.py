"""Which stepping kernel runs (the rule itself: tests/compiled/), and that its source and a
compiled build step alike, whatever numbers they are given."""

from __future__ import annotations

from collections.abc import Callable

import pytest

from mavdq.sim.physics import MockConfig, Plant, kernel_select


def test_the_source_loads_as_plain_python() -> None:
    module = kernel_select.load_source()
    assert str(module.__file__).endswith("kernel.py")
    assert module.run_steps is not kernel_select.KERNEL.run_steps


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
