"""Where a campaign's flights run: this machine's cores, or a Dask cluster.

Both hand each flight to :mod:`.run` and give the rows back in the plan's order,
whatever finished first, so the files of a campaign do not depend on where it ran.

**Local** (the default): a ``ProcessPoolExecutor`` of ``--workers`` processes. They are
forked from a fork server that has imported mavdq once (no start-up per flight, nor per
worker), and each gets the plan once, in its initializer. Workers leave the terminal's
process group: Ctrl-C (or SIGTERM, SIGHUP) stops the campaign, and the flights in
progress finish first rather than landing half-way as ``mavdq fly`` would; a second one
ends it at once.

**Cluster** (``--cluster tcp://HOST:8786``): an existing ``dask.distributed`` scheduler.
The plan is scattered to every worker once, then one task per flight. The workers need
the same mavdq installed (and, for ``--logs``, the log folder is theirs). ``distributed``
is imported only here: ``pip install 'mavdq[cluster]'``.
"""

from __future__ import annotations

import contextlib
import os
import signal
import threading
from collections.abc import Callable, Iterable, Iterator, Sequence
from types import FrameType
from typing import TYPE_CHECKING, Any

from mavdq.campaign.plan import CampaignPlan, FlightSpec
from mavdq.campaign.run import Row, fly_in_worker, fly_one, init_worker
from mavdq.errors import UserError

if TYPE_CHECKING:
    from concurrent.futures import Future, ProcessPoolExecutor

OnRow = Callable[[int, Row], None]
"""told of each row as it arrives: its index in the plan's flights, and the row"""

PRELOAD = ("mavdq.campaign.run", "mavdq.service.runner", "mavdq.service.lockstep",
           "mavdq.sim.autopilot", "mavdq.sim.physics", "mavdq.control.registry")  # fmt: skip
"""what the fork server imports once, so that no worker imports it again"""
STOP_POLL_S = 0.1
"""how often the local pool's loop looks whether a signal asked it to stop"""
CONNECT_TIMEOUT_S = 10.0
"""how long to wait for the Dask scheduler before giving up (exit 2)"""


def default_workers() -> int:
    """The cores this process may run on."""
    try:
        return len(os.sched_getaffinity(0))
    except AttributeError:  # not on Linux
        return os.cpu_count() or 1


def run_local(
    plan: CampaignPlan,
    specs: Sequence[FlightSpec],
    *,
    workers: int,
    log_root: str | None = None,
    on_row: OnRow | None = None,
    stop: StopRequest | None = None,
) -> list[Row]:
    """Fly ``specs`` on ``workers`` local processes; their rows, in ``specs``' order.
    ``stop``: the caller's, which already takes the signals (:func:`handling_signals`);
    without one, the pool takes them from before it starts to after it has shut down."""
    import multiprocessing
    from concurrent.futures import FIRST_COMPLETED, ProcessPoolExecutor, wait

    if not specs:
        return []
    context = multiprocessing.get_context("forkserver")
    context.set_forkserver_preload(list(PRELOAD))
    rows: list[Row | None] = [None] * len(specs)
    with contextlib.ExitStack() as stack:
        stop = stack.enter_context(_stopping(stop))
        pool = stack.enter_context(
            ProcessPoolExecutor(
                max_workers=max(1, min(workers, len(specs))),
                mp_context=context,
                initializer=init_worker,
                initargs=(plan, log_root),
            )
        )
        stop.pool = pool
        futures: dict[Future[Row], int] = {}
        try:
            for i, spec in enumerate(specs):
                if stop.requested():
                    break
                futures[pool.submit(fly_in_worker, spec)] = i
            pending = set(futures)
            while pending and not stop.requested():
                done, pending = wait(pending, timeout=STOP_POLL_S, return_when=FIRST_COMPLETED)
                if stop.requested():  # before the results: a second signal broke the pool
                    break
                for future in sorted(done, key=futures.__getitem__):
                    _arrived(rows, futures[future], future.result(), on_row)
            stop.check()
        except BaseException:
            # The flights in progress, and those already handed to a worker, still run to
            # their end here: keep what they flew.
            pool.shutdown(wait=True, cancel_futures=True)
            _late(
                rows, futures.items(), on_row, lambda f: not f.cancelled() and f.exception() is None
            )
            raise
        finally:
            stop.pool = None
    return _complete(rows)


STOP_SIGNALS = (signal.SIGINT, signal.SIGTERM, signal.SIGHUP)


SignalHandler = Callable[[int, FrameType | None], None]


@contextlib.contextmanager
def handling_signals(
    handler: SignalHandler, numbers: Sequence[int] = STOP_SIGNALS
) -> Iterator[None]:
    """``handler`` takes the signals ``numbers`` while the block lasts, and the previous
    handlers are back after it. A signal the process ignores stays ignored (``nohup``, a
    background job's SIGINT). Only the main thread can take signals: elsewhere nothing
    changes. The signals wait while the handlers change hands, so one that comes then is
    taken whole by the old handler or by the new, and an exception the old one raises
    leaves no handler half-installed."""
    previous: dict[int, Any] = {}
    taking = threading.current_thread() is threading.main_thread()
    try:
        if taking:
            with _signals_held(numbers):
                for number in numbers:
                    if signal.getsignal(number) is not signal.SIG_IGN:
                        previous[number] = signal.signal(number, handler)
        yield
    finally:
        if previous:
            with _signals_held(numbers):
                for number, before in previous.items():
                    signal.signal(number, before)


@contextlib.contextmanager
def _signals_held(numbers: Sequence[int]) -> Iterator[None]:
    """``numbers`` blocked for this thread while the block lasts; one that came meanwhile
    is delivered when it ends (where there is no signal mask, nothing is held)."""
    if not hasattr(signal, "pthread_sigmask"):
        yield
        return
    before = signal.pthread_sigmask(signal.SIG_BLOCK, ())  # the mask, unchanged
    try:
        signal.pthread_sigmask(signal.SIG_BLOCK, numbers)
        yield
    finally:
        signal.pthread_sigmask(signal.SIG_SETMASK, before)


class StopRequest:
    """A campaign's signal handler (:func:`handling_signals`). Ctrl-C, SIGTERM
    (``timeout``, a batch scheduler, CI's cancel) or SIGHUP stop the campaign: the first
    is counted here, and the campaign's code raises KeyboardInterrupt where it looks
    (:meth:`check`; the pools every :data:`STOP_POLL_S`); the flights in progress fly to
    their end to be kept. Another kills the local pool's workers, and the campaign ends at
    once with the rows it has. (The workers are out of the terminal's process group, so
    nothing else stops them.)

    The handler raises nothing itself. Raised from a signal handler, a KeyboardInterrupt
    lands on whatever line the main thread is on: inside concurrent.futures it left the
    pool half-started (its shutdown then failed, "cannot join thread before it is
    started": exit 2), and inside the ``exec`` that makes a dataclass or a named tuple
    while a module imports it made CPython end the process by SIGINT at exit, even though
    the interrupt was caught and the command returned 130."""

    def __init__(self) -> None:
        self.count = 0
        self.pool: ProcessPoolExecutor | None = None

    def __call__(self, signum: int, frame: FrameType | None) -> None:
        self.count += 1
        if self.count > 1 and self.pool is not None:
            # No public way before Python 3.14 (ProcessPoolExecutor.kill_workers).
            processes: dict[int, Any] = getattr(self.pool, "_processes", None) or {}
            for process in list(processes.values()):
                with contextlib.suppress(OSError):
                    process.kill()

    def requested(self) -> bool:
        """Whether a signal asked to stop (a call: a signal may come between two looks)."""
        return self.count > 0

    def check(self) -> None:
        """KeyboardInterrupt here, if a signal asked to stop."""
        if self.requested():
            raise KeyboardInterrupt


@contextlib.contextmanager
def _stopping(stop: StopRequest | None) -> Iterator[StopRequest]:
    """A pool's stop request: the caller's (which already takes the signals), or one that
    takes them for as long as the block lasts; a stop already asked for raises here."""
    with contextlib.ExitStack() as stack:
        if stop is None:
            stop = StopRequest()
            stack.enter_context(handling_signals(stop))
        stop.check()
        yield stop


def run_cluster(
    plan: CampaignPlan,
    specs: Sequence[FlightSpec],
    *,
    address: str,
    log_root: str | None = None,
    on_row: OnRow | None = None,
    stop: StopRequest | None = None,
) -> list[Row]:
    """Fly ``specs`` on the Dask cluster at ``address``; their rows, in ``specs``' order.
    ``stop``: as :func:`run_local`'s. A stop while the client connects acts once it has
    connected or given up (:data:`CONNECT_TIMEOUT_S`)."""
    import importlib
    import time

    try:
        # Through Any: distributed's API is only partly typed (mypy strict would refuse
        # every call), and mypy then needs no distributed installed to check this module.
        distributed: Any = importlib.import_module("distributed")
    except ImportError:
        raise UserError(
            "--cluster needs dask's 'distributed' package: pip install 'mavdq[cluster]'"
        ) from None
    if not specs:
        return []
    rows: list[Row | None] = [None] * len(specs)
    with _stopping(stop) as stop:
        try:
            client = distributed.Client(address, timeout=CONNECT_TIMEOUT_S)
        except (OSError, TimeoutError, ValueError) as exc:
            raise UserError(f"--cluster {address}: no Dask scheduler answered ({exc})") from None
        with client:
            shared = client.scatter(plan, broadcast=True)
            futures = [client.submit(fly_one, shared, spec, log_root, pure=False) for spec in specs]
            index = {future.key: i for i, future in enumerate(futures)}
            try:
                arriving = distributed.as_completed(futures)
                while not arriving.is_empty():
                    stop.check()
                    if not arriving.has_ready():
                        time.sleep(STOP_POLL_S)
                        continue
                    for future in arriving.next_batch(block=False):
                        _arrived(rows, index[future.key], future.result(), on_row)
                stop.check()
            except BaseException:
                # The finished ones first: cancelling marks every future it is given as
                # cancelled, finished or not, and their rows could no longer be fetched.
                finished = [(f, i) for i, f in enumerate(futures) if f.status == "finished"]
                client.cancel([f for f in futures if f.status != "finished"])
                _late(rows, finished, on_row, lambda f: True)
                raise
    return _complete(rows)


def _arrived(rows: list[Row | None], index: int, row: Row, on_row: OnRow | None) -> None:
    rows[index] = row
    if on_row is not None:
        on_row(index, row)


def _late(
    rows: list[Row | None],
    futures: Iterable[tuple[Any, int]],
    on_row: OnRow | None,
    finished: Callable[[Any], bool],
) -> None:
    """After a stop: every flight that finished but was not handed on yet, handed on."""
    for future, index in futures:
        if rows[index] is None and future.done() and finished(future):
            _arrived(rows, index, future.result(), on_row)


def _complete(rows: list[Row | None]) -> list[Row]:
    missing = [i for i, row in enumerate(rows) if row is None]
    assert not missing, f"flights without a row: {missing}"
    return [row for row in rows if row is not None]
