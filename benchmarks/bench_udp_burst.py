"""How long the second datagram of a burst waits once the first has been handled.

PX4 and the mock send LOCAL_POSITION_NED just before the ATTITUDE that ticks mavdq's
loop, so the ATTITUDE is usually queued on the socket while the position is handled
(bench_wire_latency.py's docstring). asyncio's datagram transport reads one datagram
per readiness event and goes back to ``select`` before the next; mavdq's
:class:`~mavdq.link.transports.udp.UdpTransport` reads what is queued in the same event.

Each round sends bursts of two datagrams over loopback to a ``udpin`` receiver, one
burst every 2 ms, and times the end of the first datagram's handler to the start of
the second's (``perf_counter_ns``); the handler of the first can be given busy work
(``--work`` iterations of a loop) to stand in for the position's handling. The two
receivers take turns, round by round, in one process, so a busy machine slows both.
Run: ``python benchmarks/bench_udp_burst.py [--bursts 2000] [--rounds 3] [--work 0]``.
"""

from __future__ import annotations

import argparse
import asyncio
import socket
import time
from collections.abc import Callable
from typing import Any

from mavdq.link.connection import parse_connection
from mavdq.link.transports.udp import UdpTransport

BURST_PERIOD_S = 0.002


class _Stock(asyncio.DatagramProtocol):
    def __init__(self, receiver: Callable[[bytes], None]) -> None:
        self.receiver = receiver

    def datagram_received(self, data: bytes, addr: Any) -> None:
        self.receiver(data)


async def _open(kind: str, receiver: Callable[[bytes], None]) -> tuple[Any, Callable[[], None]]:
    """A udpin receiver on a free loopback port: its address and its close."""
    if kind == "mavdq":
        transport = await UdpTransport.open(parse_connection("udpin:127.0.0.1:0"))
        transport.set_receiver(receiver)
        return transport.local_address, transport.close
    loop = asyncio.get_running_loop()
    stock, _ = await loop.create_datagram_endpoint(
        lambda: _Stock(receiver), local_addr=("127.0.0.1", 0)
    )
    return stock.get_extra_info("sockname"), stock.close


async def gaps_us(kind: str, bursts: int, work: int) -> list[float]:
    """The wait of every burst's second datagram, µs."""
    gaps: list[float] = []
    first_done = [0]

    def receiver(data: bytes) -> None:
        now = time.perf_counter_ns()
        if data == b"1":
            spin = 0
            for i in range(work):
                spin += i
            first_done[0] = time.perf_counter_ns()
        elif first_done[0]:
            gaps.append((now - first_done[0]) / 1000.0)
            first_done[0] = 0

    address, close = await _open(kind, receiver)
    sender = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    sender.bind(("127.0.0.1", 0))
    try:
        for _ in range(bursts):
            sender.sendto(b"1", address)
            sender.sendto(b"2", address)
            await asyncio.sleep(BURST_PERIOD_S)
    finally:
        sender.close()
        close()
    return gaps


def _quantile(values: list[float], q: float) -> float:
    ordered = sorted(values)
    return ordered[min(len(ordered) - 1, int(q * len(ordered)))]


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--bursts", type=int, default=2000, help="bursts per round")
    parser.add_argument("--rounds", type=int, default=3)
    parser.add_argument("--work", type=int, default=0, help="busy loop in the first handler")
    args = parser.parse_args()
    kinds = ("mavdq", "asyncio")
    pooled: dict[str, list[float]] = {kind: [] for kind in kinds}
    for _ in range(args.rounds):
        for kind in kinds:
            pooled[kind] += asyncio.run(gaps_us(kind, args.bursts, args.work))
    print(
        f"second datagram of a burst: end of the first's handler → start of its own, µs "
        f"({args.rounds} rounds × {args.bursts} bursts, --work {args.work})"
    )
    print(f"{'receiver':36} {'bursts':>7} {'p50':>7} {'p90':>7} {'p99':>7} {'× asyncio p50':>14}")
    stock_p50 = _quantile(pooled["asyncio"], 0.5)
    labels = {
        "mavdq": "mavdq UdpTransport (reads the burst)",
        "asyncio": "asyncio datagram transport",
    }
    for kind in kinds:
        gaps = pooled[kind]
        p50 = _quantile(gaps, 0.5)
        print(
            f"{labels[kind]:36} {len(gaps):7d} {p50:7.1f} {_quantile(gaps, 0.9):7.1f} "
            f"{_quantile(gaps, 0.99):7.1f} {p50 / stock_p50:14.2f}"
        )


if __name__ == "__main__":
    main()
