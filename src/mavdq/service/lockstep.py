"""The whole service on the built-in mock's virtual clock (DESIGN §4).

An asyncio event loop whose ``time()`` is the mock's virtual time and whose
selector, instead of blocking until the next timer, runs the simulation up to
it and delivers the packets that fall on the way. ``asyncio.sleep``, timeouts,
``call_at`` and the link layer all work unchanged, so the code that flies SITL
flies the mock here, faster than real time. With ``pace`` the same loop waits
for the wall clock to catch up (``mavdq fly --realtime``).
"""

from __future__ import annotations

import asyncio
import heapq
import selectors
import time
from collections.abc import Callable, Mapping
from typing import TYPE_CHECKING, Any, TypeVar, TypeVarTuple

from mavdq.sim.lockstep import LockstepMock

if TYPE_CHECKING:
    from concurrent.futures import Executor

    from _typeshed import FileDescriptorLike

_T = TypeVar("_T")
_Ts = TypeVarTuple("_Ts")

IDLE_ADVANCE_S = 0.05
"""With nothing scheduled, run the simulation this far ahead before looking again."""
_MAXIMUM_SELECT_TIMEOUT: float = asyncio.base_events.MAXIMUM_SELECT_TIMEOUT  # type: ignore[attr-defined]
"""the cap ``BaseEventLoop._run_once`` puts on a select's timeout (24 h)"""
INLINE_FILE_IO = True
"""Unpaced, file I/O runs in :meth:`VirtualTimeEventLoop.run_in_executor` itself, not in
a worker thread (tests/service/test_lockstep.py flies both ways)."""
MAX_BATCH = 64
"""Packets one ``select`` delivers at most before the loop looks at its real file
descriptors again (a signal's wake-up, the self-pipe)."""


class LockstepTransport:
    """The link layer's Transport, wired to the in-process mock at virtual time."""

    def __init__(self, mock: LockstepMock) -> None:
        self.mock = mock
        self._receiver: Callable[[bytes], None] | None = None
        self.closed = False

    def send(self, data: bytes) -> None:
        if not self.closed:
            self.mock.send(data)

    def set_receiver(self, callback: Callable[[bytes], None]) -> None:
        self._receiver = callback

    def close(self) -> None:
        self.closed = True

    def deliver(self, data: bytes) -> None:
        if self._receiver is not None and not self.closed:
            self._receiver(data)


class _SimulatingSelector(selectors.BaseSelector):
    """ "Waiting" means advancing the simulation, except while a worker thread runs.

    Paced, file I/O (aiofiles) runs in the loop's executor (unpaced it runs in
    :meth:`VirtualTimeEventLoop.run_in_executor` itself). Were the simulation to run on
    while a write is in flight, how far it got would depend on the wall clock and
    the flight would not be deterministic; so with work in flight the selector
    waits for real on the loop's self-pipe (where finished work is announced) and
    the virtual clock stands still.
    """

    def __init__(self, transport: LockstepTransport, pace: bool) -> None:
        self._transport = transport
        self._real = selectors.DefaultSelector()
        self.pace = pace
        """waiting for the wall clock to catch up (``mavdq fly --realtime``)"""
        self.loop: asyncio.BaseEventLoop | None = None
        """the loop this selector serves (set by it): read to batch deliveries"""
        self.batch = 1 if pace else MAX_BATCH
        self._wall0 = time.monotonic()
        self._virtual0 = transport.mock.now
        self.in_flight = 0

    def register(
        self, fileobj: FileDescriptorLike, events: int, data: Any = None
    ) -> selectors.SelectorKey:
        return self._real.register(fileobj, events, data)

    def unregister(self, fileobj: FileDescriptorLike) -> selectors.SelectorKey:
        return self._real.unregister(fileobj)

    def get_map(self) -> Mapping[FileDescriptorLike, selectors.SelectorKey]:
        return self._real.get_map()

    def select(self, timeout: float | None = None) -> list[tuple[selectors.SelectorKey, int]]:
        if self.in_flight:
            return self._real.select(None if timeout is None else max(0.0, timeout))
        ready = self._real.select(0)
        if ready:
            return ready
        mock = self._transport.mock
        horizon = IDLE_ADVANCE_S if timeout is None else max(0.0, timeout)
        item = mock.next_packet(mock.now + horizon)
        if self.pace:
            lag = (mock.now - self._virtual0) - (time.monotonic() - self._wall0)
            if lag > 0:
                time.sleep(lag)
        if item is not None:
            self._transport.deliver(item[1])
            if self.batch > 1:
                self._deliver_while_idle()
        return []

    def _deliver_while_idle(self) -> None:
        """Deliver the next packets here, as long as the loop would do nothing between
        them but come back to ``select`` with the timeout computed below.

        One iteration of asyncio's loop per packet (10 000 per hover) was 2-4 % of a
        lockstep flight's CPU. The flight is the same bit for bit: a packet is delivered here
        only when no callback is ready, the loop is not stopping, no file I/O is in flight
        (``select`` then waits for it on the wall clock, see the class) and no timer falls
        due before ``now`` (what ``BaseEventLoop._run_once`` would run after this select), and
        the deadline is the one ``_run_once`` would compute, from its earliest timer that
        is not cancelled (tests/service/test_lockstep.py flies both ways).
        """
        loop = self.loop
        if loop is None:
            return
        mock = self._transport.mock
        resolution: float = loop._clock_resolution  # type: ignore[attr-defined]
        for _ in range(self.batch - 1):
            if loop._ready or loop._stopping or self.in_flight:  # type: ignore[attr-defined]
                return
            scheduled: list[asyncio.TimerHandle] = loop._scheduled  # type: ignore[attr-defined]
            while scheduled and scheduled[0].cancelled():
                # as _run_once drops a cancelled head: the live head is then the earliest
                handle = heapq.heappop(scheduled)
                handle._scheduled = False  # type: ignore[attr-defined]
                loop._timer_cancelled_count -= 1  # type: ignore[attr-defined]
            now = mock.now
            when = scheduled[0].when() if scheduled else None
            if when is None:
                horizon = IDLE_ADVANCE_S
            else:
                if when < now + resolution:
                    return
                horizon = min(max(0, when - now), _MAXIMUM_SELECT_TIMEOUT)
            item = mock.next_packet(now + horizon)
            if item is None:
                return
            self._transport.deliver(item[1])

    def close(self) -> None:
        self._real.close()


class VirtualTimeEventLoop(asyncio.SelectorEventLoop):
    """asyncio on the mock's clock: ``time()`` is virtual, waiting advances the simulation."""

    def __init__(self, transport: LockstepTransport, *, pace: bool = False) -> None:
        self.lockstep_transport = transport
        self._simulating = _SimulatingSelector(transport, pace)
        super().__init__(selector=self._simulating)
        self._simulating.loop = self

    def time(self) -> float:
        return self.lockstep_transport.mock.now

    def run_in_executor(
        self,
        executor: Executor | None,
        func: Callable[[*_Ts], _T],
        *args: *_Ts,
    ) -> asyncio.Future[_T]:
        """File I/O (aiofiles), the one blocking work a flight hands to an executor:
        unpaced, run here and now, since the virtual clock stands still for it either way
        and a worker thread's round trip (its wake-up, the self-pipe, the GIL) was ~8 % of
        a logged lockstep flight's CPU; paced, in the executor, so that a slow disk does
        not hold the loop that keeps the wall-clock rate."""
        if INLINE_FILE_IO and not self._simulating.pace:
            ran: asyncio.Future[_T] = self.create_future()
            try:
                ran.set_result(func(*args))
            except Exception as exc:  # as the executor's future would carry it
                ran.set_exception(exc)
            return ran
        future = super().run_in_executor(executor, func, *args)
        self._simulating.in_flight += 1

        def done(_: asyncio.Future[_T]) -> None:
            self._simulating.in_flight -= 1

        future.add_done_callback(done)
        return future
