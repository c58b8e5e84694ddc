"""Tests of the service's timers on the virtual clock ``mavdq fly`` uses on the built-in mock
(:class:`~mavdq.service.lockstep.VirtualTimeEventLoop`): waiting advances the simulation,
so every time is exact and nothing depends on the machine's load."""

from __future__ import annotations

from collections.abc import Callable, Coroutine
from typing import Any

from mavdq.service.lockstep import LockstepTransport, VirtualTimeEventLoop
from mavdq.sim.autopilot import build_autopilot
from mavdq.sim.lockstep import LockstepMock


def on_virtual_time(test: Callable[[], Coroutine[Any, Any, None]]) -> None:
    """Run ``test`` on the lockstep event loop (the mock advances while it waits; its own
    packets go nowhere)."""
    transport = LockstepTransport(LockstepMock(build_autopilot("px4", scenario="calm")))
    loop = VirtualTimeEventLoop(transport)
    try:
        loop.run_until_complete(test())
    finally:
        loop.close()
