"""The rate tick (:mod:`mavdq.control.rate_kernel`) is ``DecoupledController``'s own update,
to the bit, compiled and interpreted: setpoints, error states, every channel's terms and
compensator states, the vertical-speed bounds' shift, and the refusals with their messages.

The reference is the same controller with the tick switched off (``_tick = None``): its
methods, which the tick inlines, then run alone.
"""

from __future__ import annotations

import copy
import math
import struct
from collections.abc import Iterator
from decimal import Decimal
from math import radians
from types import ModuleType

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from mavdq.config import ControllerConfig
from mavdq.control import rate_kernel_select
from mavdq.control.decoupled import DecoupledController
from mavdq.control.extended import ExtendedController
from mavdq.control.types import RateSetpoint, Reference, VehicleState

KERNELS: dict[str, ModuleType] = {
    "installed": rate_kernel_select.KERNEL,
    "source": rate_kernel_select.load_source(),
}


def _bits(values: object) -> object:
    """Floats as their bit patterns (0.0 and -0.0 differ, NaN equals NaN), recursively;
    anything else as it is (an int stays an int)."""
    if isinstance(values, float):
        return struct.pack("<d", values)
    if isinstance(values, (tuple, list)):
        return tuple(_bits(v) for v in values)
    if isinstance(values, dict):
        return {k: _bits(v) for k, v in values.items()}
    return values


def _on(controller: DecoupledController, kernel: ModuleType) -> DecoupledController:
    """``controller`` ticking through ``kernel``'s classes, on copies of its channel cores."""
    tick = controller._tick
    assert tick is not None
    for channel in controller.channels.values():
        core = channel.core
        channel.core = kernel.ChannelCore(
            core.name, core.order, core.gains, core.out_gain, core.ad, core.be, core.bu,
            core.compensate,
        )  # fmt: skip
    ch = controller.channels
    controller._tick = kernel.RateTick(
        ch["x"].core, ch["y"].core, ch["yaw"].core, ch["z"].core,
        tick.models, tick.limits, tick.feedforward, tick.tilt_compensation,
    )  # fmt: skip
    return controller


def _pair(
    config: ControllerConfig, kernel: str, **kwargs: bool
) -> tuple[DecoupledController, DecoupledController]:
    """(through the tick, through the methods), both as ``DecoupledController`` builds them,
    on ``kernel``'s channel cores."""
    ticked = _on(DecoupledController(config, **kwargs), KERNELS[kernel])
    methods = _on(DecoupledController(config, **kwargs), KERNELS[kernel])
    methods._tick = None
    return ticked, methods


def _snapshot(controller: DecoupledController) -> object:
    status = controller.status()
    return _bits(
        (
            dict(status.errors),
            {ch: tuple(vars_of(s)) for ch, s in status.channels.items()},
            controller.height_limit_shift,
        )
    )


def vars_of(status: object) -> Iterator[object]:
    for name in ("u", "u_N", "u_R", "u_ff", "saturated", "z"):
        yield getattr(status, name)


def _tick_both(
    pair: tuple[DecoupledController, DecoupledController],
    state: VehicleState,
    reference: Reference,
) -> RateSetpoint | str:
    """One tick of each; they agree on the setpoint (or the refusal's message) and on all
    they keep. Returns the setpoint, or the message."""
    outcomes = []
    for controller in pair:
        try:
            setpoint = controller.update(state, reference)
        except (ValueError, TypeError) as exc:
            outcomes.append(f"refused: {type(exc).__name__}: {exc}")
        else:
            assert isinstance(setpoint, RateSetpoint)
            outcomes.append(setpoint)
    ticked, methods = outcomes
    if isinstance(ticked, str) or isinstance(methods, str):
        assert ticked == methods
    else:
        assert _bits((ticked.body_rates, ticked.thrust)) == _bits(
            (methods.body_rates, methods.thrust)
        )
    assert _snapshot(pair[0]) == _snapshot(pair[1])
    return ticked


HOVER = VehicleState((0.0, 0.0, -5.0), (0.0, 0.0, 0.0), (0.0, 0.0, 0.0), (0.0, 0.0, 0.0))
AT_HOVER = Reference(position=(0.0, 0.0, -5.0))


def _variants(x650: ControllerConfig) -> dict[str, tuple[ControllerConfig, dict[str, bool]]]:
    no_ff = x650.model_copy(update={"reference_feedforward": False})
    return {
        "paper": (x650, {}),
        "nominal": (x650, {"compensate": False}),
        "no tilt compensation": (x650, {"tilt_compensation": False}),
        "no feed-forward": (no_ff, {}),
    }


def test_the_paper_controller_ticks_through_the_kernel_and_the_extended_one_does_not(
    x650: ControllerConfig, paper: ControllerConfig
) -> None:
    assert DecoupledController(x650)._tick is not None
    assert DecoupledController(x650, compensate=False)._tick is not None
    assert DecoupledController(paper)._tick is None  # torque level
    assert ExtendedController(x650)._tick is None  # its own error states

    class OwnBounds(DecoupledController):
        def _angle_rate_bounds(self, angle: float) -> tuple[float, float]:
            return -0.1, 0.1

    assert OwnBounds(x650)._tick is None  # a subclass's method is never bypassed


@pytest.mark.parametrize("kernel", list(KERNELS))
def test_each_branch_of_the_tick_is_the_methods_to_the_bit(
    x650: ControllerConfig, kernel: str
) -> None:
    """Hand-picked ticks, each checked to reach the branch it names."""
    rp = radians(x650.limits.roll_pitch_rate_dps)
    for name, (config, kwargs) in _variants(x650).items():
        pair = _pair(config, kernel, **kwargs)
        for controller in pair:
            controller.reset(HOVER, AT_HOVER)
        level = _tick_both(pair, HOVER, AT_HOVER)
        assert isinstance(level, RateSetpoint) and level.body_rates == (0.0, 0.0, 0.0), name
        # a diagonal reference far off, tilted on both axes: the tilt cut binds
        tilted = VehicleState((0.0, 0.0, -5.0), (0.0, 0.0, 0.0), (0.3, -0.3, 0.2), (0.0,) * 3)
        far = Reference(position=(30.0, 30.0, -5.0), yaw=0.2)
        _tick_both(pair, tilted, far)
        # beyond the tilt limit and spinning: the body-rate clamp, told back to the channels
        spun = VehicleState((0.0, 0.0, -5.0), (2.0, -1.0, 0.5), (0.7, 0.6, -3.0), (3.0, -2.0, 4.0))
        clamped = _tick_both(pair, spun, Reference(position=(-40.0, 20.0, -9.0), yaw=3.1))
        assert isinstance(clamped, RateSetpoint)
        assert max(abs(v) for v in clamped.body_rates[:2]) == rp, name
        # far below the reference: the height saturates, then a tick unsaturated again
        low = VehicleState((0.0, 0.0, 0.0), (0.0, 0.0, 3.0), (0.0, 0.0, 0.0), (0.0, 0.0, 0.0))
        _tick_both(pair, low, AT_HOVER)
        assert pair[0].channels["z"].status.saturated, name
        for _ in range(3):
            _tick_both(pair, HOVER, AT_HOVER)
        # one angle zero: the channels' own bounds, no cut
        _tick_both(
            pair, VehicleState((1.0, -2.0, -5.0), (0.5, 0.1, 0.0), (0.0, 0.4, 1.0), (0.1,) * 3), far
        )
        # frozen, then resumed at another state: the learned u_R kept by both
        for controller in pair:
            controller.set_frozen(True)
        _tick_both(pair, tilted, far)
        for controller in pair:
            controller.set_frozen(False)
            controller.resume(tilted, far)
        assert _snapshot(pair[0]) == _snapshot(pair[1])
        _tick_both(pair, tilted, far)


@pytest.mark.parametrize("kernel", list(KERNELS))
def test_refusals_are_the_methods_with_their_message(x650: ControllerConfig, kernel: str) -> None:
    pair = _pair(x650, kernel)
    for controller in pair:
        controller.reset(HOVER, AT_HOVER)
    _tick_both(pair, HOVER, AT_HOVER)
    nan = VehicleState((math.nan, 0.0, -5.0), (0.0,) * 3, (0.0,) * 3, (0.0,) * 3)
    refused = _tick_both(pair, nan, AT_HOVER)
    assert isinstance(refused, str) and "non-finite state or reference" in refused
    infinite_yaw = VehicleState((0.0, 0.0, -5.0), (0.0,) * 3, (0.0, 0.0, math.inf), (0.0,) * 3)
    assert isinstance(_tick_both(pair, infinite_yaw, AT_HOVER), str)
    # finite errors whose command overflows: the channel refuses it
    huge = VehicleState((1.7e308, 0.0, -5.0), (0.0,) * 3, (0.0,) * 3, (0.0,) * 3)
    refused = _tick_both(pair, huge, AT_HOVER)
    assert isinstance(refused, str) and "refusing a non-finite input" in refused
    _tick_both(pair, HOVER, AT_HOVER)  # and both go on alike


@pytest.mark.parametrize("kernel", list(KERNELS))
def test_what_is_not_a_python_float_ticks_as_python_would(
    x650: ControllerConfig, kernel: str
) -> None:
    """Ints (exact, and signed zeros Python's way), a numpy float32 (its own arithmetic), a
    Decimal (refused by float arithmetic): the methods compute those ticks, to the bit."""
    pair = _pair(x650, kernel)
    for controller in pair:
        controller.reset(HOVER, AT_HOVER)
    ints = VehicleState((1, -2, -5), (0, 1, 0), (0, 0, 1), (0, 0, 0))  # type: ignore[arg-type]
    _tick_both(pair, ints, Reference(position=(3, 0, -6), yaw=2))  # type: ignore[arg-type]
    level_int = VehicleState((0.0, 0.0, 0), (0.0, 0.0, 0), (0.0, 0, 0.0), (0.0,) * 3)  # type: ignore[arg-type]
    below = Reference(position=(-1.0, 0.0, -0.0), velocity=(-1.0, 0.0, -0.0))
    _tick_both(pair, level_int, below)
    big = VehicleState((0.0, 0.0, 2**53 + 1), (0.0,) * 3, (0.0,) * 3, (0.0,) * 3)  # type: ignore[arg-type]
    _tick_both(pair, big, Reference(position=(0.0, 0.0, 1)))  # type: ignore[arg-type]
    f32 = VehicleState((0.0, 0.0, -5.0), (0.0,) * 3, (np.float32(0.01), 0.0, 0.0), (0.0,) * 3)  # type: ignore[arg-type]
    _tick_both(pair, f32, AT_HOVER)
    decimal = VehicleState((Decimal("0.1"), 0.0, -5.0), (0.0,) * 3, (0.0,) * 3, (0.0,) * 3)  # type: ignore[arg-type]
    assert "TypeError" in str(_tick_both(pair, decimal, AT_HOVER))
    _tick_both(pair, HOVER, AT_HOVER)


@pytest.mark.parametrize("kernel", list(KERNELS))
def test_flags_given_as_ints_freeze_as_bools(x650: ControllerConfig, kernel: str) -> None:
    pair = _pair(x650, kernel)
    for controller in pair:
        controller.reset(HOVER, AT_HOVER)
        controller.set_frozen(1)  # type: ignore[arg-type]
    held = pair[0].channels["x"].status.z
    _tick_both(pair, VehicleState((1.0, 0.0, -5.0), (0.0,) * 3, (0.0,) * 3, (0.0,) * 3), AT_HOVER)
    assert pair[0].channels["x"].status.z == held  # frozen: not advanced
    assert pair[0].channels["x"].frozen is True


def _floats(bound: float) -> st.SearchStrategy[float]:
    return st.one_of(st.just(0.0), st.floats(-bound, bound, allow_nan=False, allow_infinity=False))


def _vec(bound: float) -> st.SearchStrategy[tuple[float, float, float]]:
    return st.tuples(_floats(bound), _floats(bound), _floats(bound))


STATES = st.builds(VehicleState, _vec(50.0), _vec(8.0), _vec(1.4), _vec(6.0))
REFERENCES = st.builds(
    Reference,
    position=_vec(50.0),
    velocity=_vec(5.0),
    acceleration=_vec(5.0),
    jerk=_vec(5.0),
    snap=_vec(5.0),
    yaw=_floats(7.0),
    yaw_rate=_floats(2.0),
    yaw_accel=_floats(2.0),
)


@pytest.mark.parametrize("kernel", list(KERNELS))
@settings(max_examples=60, deadline=None)
@given(
    ticks=st.lists(st.tuples(STATES, REFERENCES, st.booleans()), min_size=1, max_size=8),
    variant=st.sampled_from(["paper", "nominal", "no tilt compensation", "no feed-forward"]),
)
def test_random_flights_of_ticks_are_the_methods_to_the_bit(
    x650: ControllerConfig,
    kernel: str,
    ticks: list[tuple[VehicleState, Reference, bool]],
    variant: str,
) -> None:
    config, kwargs = _variants(x650)[variant]
    pair = _pair(config, kernel, **kwargs)
    for controller in pair:
        controller.reset(ticks[0][0], ticks[0][1])
    for state, reference, frozen in ticks:
        for controller in pair:
            controller.set_frozen(frozen)
        _tick_both(pair, state, reference)


def test_a_copied_controller_ticks_on_its_own_cores(x650: ControllerConfig) -> None:
    original = DecoupledController(x650)
    original.reset(HOVER, AT_HOVER)
    twin = copy.deepcopy(original)
    assert twin._tick is not None and twin._tick.x is twin.channels["x"].core
    moved = VehicleState((1.0, 0.0, -5.0), (0.0,) * 3, (0.0,) * 3, (0.0,) * 3)
    twin.update(moved, AT_HOVER)
    assert original.channels["x"].status.z != twin.channels["x"].status.z
    again = copy.deepcopy(original)
    assert again.update(moved, AT_HOVER) == original.update(moved, AT_HOVER)
