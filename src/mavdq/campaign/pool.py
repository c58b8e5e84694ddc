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
) -> list[Row]:
    """Fly ``specs`` on ``workers`` local processes; their rows, in ``specs``' order."""
    import multiprocessing
    from concurrent.futures import ProcessPoolExecutor, as_completed

    if not specs:
        return []
    context = multiprocessing.get_context("forkserver")
    context.set_forkserver_preload(list(PRELOAD))
    rows: list[Row | None] = [None] * len(specs)
    with (
        ProcessPoolExecutor(
            max_workers=max(1, min(workers, len(specs))),
            mp_context=context,
            initializer=init_worker,
            initargs=(plan, log_root),
        ) as pool,
        _stopped_by_signals(pool),
    ):
        futures: dict[Future[Row], int] = {}
        try:
            for i, spec in enumerate(specs):
                futures[pool.submit(fly_in_worker, spec)] = i
            for future in as_completed(futures):
                _arrived(rows, futures[future], future.result(), on_row)
        except BaseException:
            # The flights in progress, and those already handed to a worker, still run to
            # their end here: keep what they flew.
            pool.shutdown(wait=True, cancel_futures=True)
            _late(
                rows, futures.items(), on_row, lambda f: not f.cancelled() and f.exception() is None
            )
            raise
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
    changes."""
    previous: dict[int, Any] = {}
    if threading.current_thread() is threading.main_thread():
        for number in numbers:
            if signal.getsignal(number) is not signal.SIG_IGN:
                previous[number] = signal.signal(number, handler)
    try:
        yield
    finally:
        for number, before in previous.items():
            signal.signal(number, before)


def _stopped_by_signals(pool: ProcessPoolExecutor) -> contextlib.AbstractContextManager[None]:
    """Ctrl-C, SIGTERM (``timeout``, a batch scheduler, CI's cancel) or SIGHUP stop the
    campaign: the first raises KeyboardInterrupt, and the flights in progress fly to their
    end to be kept; another kills the workers, and the campaign ends at once with the
    rows it has. (The workers are out of the terminal's process group, so nothing else
    stops them.)"""
    stops = 0

    def on_signal(signum: int, frame: FrameType | None) -> None:
        nonlocal stops
        stops += 1
        if stops == 1:
            raise KeyboardInterrupt
        # No public way before Python 3.14 (ProcessPoolExecutor.kill_workers).
        processes: dict[int, Any] = getattr(pool, "_processes", None) or {}
        for process in list(processes.values()):
            with contextlib.suppress(OSError):
                process.kill()

    return handling_signals(on_signal)


def run_cluster(
    plan: CampaignPlan,
    specs: Sequence[FlightSpec],
    *,
    address: str,
    log_root: str | None = None,
    on_row: OnRow | None = None,
) -> list[Row]:
    """Fly ``specs`` on the Dask cluster at ``address``; their rows, in ``specs``' order."""
    import importlib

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
    try:
        client = distributed.Client(address, timeout=CONNECT_TIMEOUT_S)
    except (OSError, TimeoutError, ValueError) as exc:
        raise UserError(f"--cluster {address}: no Dask scheduler answered ({exc})") from None
    rows: list[Row | None] = [None] * len(specs)
    with client:
        shared = client.scatter(plan, broadcast=True)
        futures = [client.submit(fly_one, shared, spec, log_root, pure=False) for spec in specs]
        index = {future.key: i for i, future in enumerate(futures)}
        try:
            for future in distributed.as_completed(futures):
                _arrived(rows, index[future.key], future.result(), on_row)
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
