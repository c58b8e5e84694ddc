"""The geofence's quick check (:mod:`mavdq.service.fence_kernel`) is ``Fence``'s own
clearance, stopping distances and clamp, to the bit, compiled and interpreted; and a guard
with it gives what the guard gives without it."""

from __future__ import annotations

import struct
from pathlib import Path
from types import ModuleType

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from mavdq import compiled
from mavdq.config import load_controller_config
from mavdq.config.schema import BoxFence, CylinderFence
from mavdq.control.types import Reference, Vec3
from mavdq.service import geofence
from mavdq.service.geofence import Fence, FenceBrake, FenceGuard, fence_brake

REPO = Path(__file__).resolve().parents[2]
BRAKE = fence_brake(load_controller_config(REPO / "configs/x650.yaml"))
ORIGIN = (10.0, -5.0, 2.0)
FENCES = {
    "cylinder": CylinderFence(
        shape="cylinder", radius_m=5.0, height_max_m=4.0, margin_m=0.5, land_after_s=2.0
    ),
    "box": BoxFence(
        shape="box", north_min_m=-2.0, north_max_m=6.0, east_min_m=-3.0, east_max_m=1.0,
        height_max_m=4.0, margin_m=0.5, land_after_s=2.0,
    ),
}  # fmt: skip
KERNELS: dict[str, ModuleType] = {
    "installed": geofence.QUICK_KERNEL,
    "source": compiled.load_source("mavdq.service._fence_test_source", geofence.QUICK_SOURCE),
}


def _quick(fence: Fence, kernel: str, brake: FenceBrake = BRAKE) -> object:
    """``fence.quick_check(brake)``, from ``kernel``'s class."""
    made = fence.quick_check(brake)
    return KERNELS[kernel].QuickCheck(made.cylinder, made.limits, made.origin, made.brake)


def _passes_by_the_methods(
    fence: Fence, here: Vec3, velocity: Vec3, reference: Vec3
) -> tuple[bool, float]:
    """What FenceGuard's full path decides: the vehicle inside, and nothing clamped."""
    clearance = fence.clearance(here)
    if clearance < 0.0:
        return False, clearance
    stopping = fence.stopping(here, velocity, BRAKE)
    _, moved = fence.clamp(reference, fence.config.margin_m, stopping)
    return not any(moved), clearance


def _near(span: float) -> st.SearchStrategy[float]:
    """Around the fences above: inside, at the walls, outside; and exact zeros."""
    return st.one_of(st.just(0.0), st.floats(-span, span, allow_nan=False))


def _point(span: float) -> st.SearchStrategy[Vec3]:
    return st.tuples(
        _near(span).map(lambda v: v + ORIGIN[0]),
        _near(span).map(lambda v: v + ORIGIN[1]),
        _near(span).map(lambda v: v + ORIGIN[2]),
    )


@pytest.mark.parametrize("kernel", list(KERNELS))
@pytest.mark.parametrize("shape", list(FENCES))
@settings(max_examples=300, deadline=None)
@given(here=_point(8.0), velocity=_point(6.0), reference=_point(8.0))
def test_the_quick_check_decides_as_the_fence_methods(
    shape: str, kernel: str, here: Vec3, velocity: Vec3, reference: Vec3
) -> None:
    fence = Fence(FENCES[shape], ORIGIN)
    velocity = (velocity[0] - ORIGIN[0], velocity[1] - ORIGIN[1], velocity[2] - ORIGIN[2])
    quick = _quick(fence, kernel)
    passes = quick.passes(here, velocity, reference)  # type: ignore[attr-defined]
    expected, clearance = _passes_by_the_methods(fence, here, velocity, reference)
    assert passes == expected
    assert struct.pack("<d", quick.clearance) == struct.pack("<d", clearance)  # type: ignore[attr-defined]


@pytest.mark.parametrize("kernel", list(KERNELS))
@pytest.mark.parametrize("shape", list(FENCES))
def test_each_way_out_of_the_quick_check_is_taken(shape: str, kernel: str) -> None:
    """Hand-picked: inside and free; the vehicle outside; the reference past a wall, past
    the ceiling; a reference inside that the stopping distance toward a wall moves."""
    fence = Fence(FENCES[shape], ORIGIN)
    quick = _quick(fence, kernel)
    n0, e0, d0 = ORIGIN
    still = (0.0, 0.0, 0.0)
    hover = (n0, e0, d0 - 2.0)
    cases = {
        "free": (hover, still, hover, True),
        "vehicle outside": ((n0 + 30.0, e0, d0 - 2.0), still, hover, False),
        "reference past a wall": (hover, still, (n0, e0 - 20.0, d0 - 2.0), False),
        "reference past the ceiling": (hover, still, (n0, e0, d0 - 9.0), False),
        "braking toward a wall": (hover, (0.0, -6.0, 0.0), (n0, e0 - 2.0, d0 - 2.0), False),
        "braking toward the ceiling": (hover, (0.0, 0.0, -5.0), (n0, e0, d0 - 3.3), False),
    }
    if shape == "box":  # a stopping distance deeper than the room: the limit is the far face's
        at_south = (n0 + FENCES["box"].north_min_m + 0.5, e0, d0 - 2.0)  # type: ignore[union-attr]
        cases["at the far limit, racing north"] = (hover, (9.0, 0.0, 0.0), at_south, True)
    for name, (here, velocity, reference, free) in cases.items():
        assert _passes_by_the_methods(fence, here, velocity, reference)[0] == free, name
        assert quick.passes(here, velocity, reference) == free, name  # type: ignore[attr-defined]


@pytest.mark.parametrize("kernel", list(KERNELS))
def test_what_is_not_a_python_float_goes_to_the_full_path(kernel: str) -> None:
    quick = _quick(Fence(FENCES["box"], ORIGIN), kernel)
    hover = (ORIGIN[0], ORIGIN[1], ORIGIN[2] - 2.0)
    assert quick.passes(hover, (0.0, 0.0, 0.0), hover)  # type: ignore[attr-defined]
    assert not quick.passes((10, -5, 0), (0.0, 0.0, 0.0), hover)  # type: ignore[attr-defined]
    assert not quick.passes(hover, (0.0, 0.0, np.float32(0.0)), hover)  # type: ignore[attr-defined]


class _Never:
    """A quick check that never passes: the guard's full path alone."""

    clearance = 0.0

    def passes(self, *_: object) -> bool:
        return False


@pytest.mark.parametrize("shape", list(FENCES))
def test_a_guard_with_the_quick_check_gives_what_its_full_path_gives(shape: str) -> None:
    """A mission leg out through the fence and back, flown past it by a vehicle that
    overshoots: every reference, phase and statistic the same with and without it."""
    n0, e0, d0 = ORIGIN
    positions = [(n0 + 0.1 * k, e0 - 0.05 * k, d0 - 2.0 - 0.02 * k) for k in range(-20, 120)]

    def source(t: float) -> tuple[str, Reference]:
        k = round(t * 10)
        goal = positions[min(len(positions) - 1, max(0, k + 5))]
        return "leg", Reference(position=goal, velocity=(1.0, -0.5, -0.2), yaw=0.3)

    guards = []
    for quick in (True, False):
        index = {"k": 0}

        def vehicle(index: dict[str, int] = index) -> tuple[Vec3, Vec3]:
            k = index["k"]
            return positions[k], (1.0, -0.5, -0.2) if k < 100 else (-1.0, 0.5, 0.2)

        guard = FenceGuard(Fence(FENCES[shape], ORIGIN), source, vehicle, BRAKE)
        if not quick:
            guard._quick = _Never()  # type: ignore[assignment]
        outputs = []
        for k in range(len(positions)):
            index["k"] = k
            outputs.append(guard(k / 10))
        guards.append((outputs, guard.report(), guard.pushing_since, guard.stats.events))
    with_quick, without = guards
    assert with_quick == without
    assert with_quick[1]["reference_clamped_ticks"] > 0  # the leg did reach the fence
    assert with_quick[1]["vehicle_outside_ticks"] > 0
