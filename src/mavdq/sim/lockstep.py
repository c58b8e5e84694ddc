"""In-process runner on a virtual clock: the mock autopilot without sockets or wall time.

The offboard service drives the mock through ``LockstepMock`` and builds its virtual
clock on ``now``::

    mock = LockstepMock(build_autopilot("px4"))
    mock.send(packet)                       # client -> autopilot, at mock.now
    item = mock.next_packet(deadline=mock.now + 0.01)
    if item is None:                        # nothing before the deadline; now == deadline
        ...
    else:
        t, data = item                      # delivered at t (latency applied); now == t

Contract:

* ``now`` only moves forward, and only inside ``next_packet`` (or ``advance_to``);
* ``next_packet(deadline)`` runs the simulation until the next packet for the client
  is delivered or ``deadline`` is reached, whichever comes first; on a packet it
  returns ``(t, bytes)`` and sets ``now = t``, at the deadline it returns None and
  sets ``now = deadline``. Packets due at the same instant come one per call, in order;
* ``send`` hands bytes to the autopilot at ``now``; its answers come out of later
  ``next_packet`` calls (after the scenario's telemetry latency);
* physics runs on its own grid (``physics_dt``); events fall on the first physics
  step at or after their time.
"""

from __future__ import annotations

from collections import deque
from typing import Any

from mavdq.sim.autopilot.base import MockAutopilot


class LockstepMock:
    """A mock autopilot stepped only when its client asks for the next packet."""

    def __init__(self, autopilot: MockAutopilot[Any]) -> None:
        self.autopilot = autopilot
        self._now = autopilot.now
        self._pending: deque[tuple[float, bytes]] = deque()

    @property
    def now(self) -> float:
        """Virtual time in seconds since the mock booted (its ``time_boot_ms`` clock)."""
        return self._now

    def send(self, data: bytes) -> None:
        """Client -> autopilot bytes at the current virtual time."""
        self.autopilot.receive(data, max(self._now, self.autopilot.now))

    def next_packet(self, deadline: float) -> tuple[float, bytes] | None:
        """The next packet to the client, or None when ``deadline`` comes first."""
        if not self._pending:
            if deadline > self.autopilot.now:
                self._pending.extend(self.autopilot.advance(deadline, stop_on_output=True))
            else:
                # still drain whatever is due right now
                self._pending.extend(
                    self.autopilot.advance(self.autopilot.now, stop_on_output=True)
                )
        if self._pending and self._pending[0][0] <= deadline + 1e-9:
            t, data = self._pending.popleft()
            self._now = max(self._now, t)
            return t, data
        self._now = max(self._now, deadline)
        return None

    def advance_to(self, t: float) -> list[tuple[float, bytes]]:
        """Run to ``t`` and return every packet delivered on the way (for scripted tests)."""
        out = list(self._pending)
        self._pending.clear()
        out.extend(self.autopilot.advance(t))
        self._now = max(self._now, t)
        return out
