"""The mock as a server: the sans-IO autopilot on a socket or serial line, paced by the wall
clock (``mavdq sim``).

Where it serves (``--listen``, a :class:`ListenAddress`), as pymavlink connection strings
seen from the autopilot's side:

* ``udpout:HOST:PORT`` (PX4 default ``udpout:127.0.0.1:14540``): send to HOST:PORT from
  an ephemeral (or given) local port, and answer whoever talks to us, as PX4 SITL's
  onboard link does (``mavlink start -u 14580 -o 14540``);
* ``udpin:HOST:PORT``: bind HOST:PORT and talk to the last peer that sent us a datagram;
* ``tcp:HOST:PORT`` / ``tcpin:HOST:PORT`` (ArduPilot default ``tcp:127.0.0.1:5760``):
  listen, one client at a time, like ArduPilot SITL's SERIAL0;
* ``pty`` / ``serial:DEVICE:BAUD``: a serial line (:mod:`mavdq.sim.serial_link`), a
  pseudo-terminal the mock opens itself or a real tty device.

Physics advances in real time (times ``speed``) in batches: every ``batch_s`` of wall
time the autopilot is advanced to the current simulated time and what it emitted is
sent. When the machine cannot keep up, the simulation slows down rather than jumping
(counted in ``RunnerStats.overruns``).
"""

from __future__ import annotations

import asyncio
import contextlib
import socket
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

from mavdq.errors import UserError
from mavdq.link.transports.udp import local_host_for, resolve_udp
from mavdq.sim.autopilot.base import MockAutopilot

DEFAULT_URLS = {"px4": "udpout:127.0.0.1:14540", "ardupilot": "tcp:127.0.0.1:5760"}
DEFAULT_BATCH_S = 0.004  # 250 Hz wall-clock pacing: two 500 Hz physics steps per batch
MAX_LAG_S = 0.25  # beyond this behind the wall clock, re-anchor instead of catching up


@dataclass(frozen=True, slots=True)
class ListenAddress:
    """Where the mock serves: a socket address, a real serial device or a pty."""

    kind: str  # "udpout" | "udpin" | "tcp" | "pty" | "serial"
    host: str  # the device for "serial"
    port: int  # the baud rate for "serial"

    def __str__(self) -> str:
        if self.kind == "pty":
            return "pty"
        return f"{self.kind}:{self.host}:{self.port}"


_FORMS = "udpout:HOST:PORT, udpin:HOST:PORT, tcp:HOST:PORT, pty or serial:DEVICE:BAUD"


def parse_listen_address(url: str) -> ListenAddress:
    """``udpout:H:P``, ``udpin:H:P``, ``tcp:H:P``, ``tcpin:H:P`` (IPv6 hosts in brackets),
    ``pty`` or ``serial:DEVICE:BAUD``."""
    if url.strip().lower() == "pty":
        return ListenAddress("pty", "", 0)
    kind, sep, rest = url.partition(":")
    kind = kind.lower()
    if kind == "tcpin":
        kind = "tcp"
    if sep and kind == "serial":
        device, colon, baud = rest.rpartition(":")
        if not colon or not device or not baud.isdigit() or int(baud) <= 0:
            raise UserError(
                f"--listen {url!r}: expected serial:DEVICE:BAUD, e.g. serial:/dev/ttyUSB0:921600"
            )
        return ListenAddress("serial", device, int(baud))
    if not sep or kind not in ("udpout", "udpin", "tcp"):
        raise UserError(f"--listen {url!r}: expected {_FORMS}")
    host, sep, port_text = rest.rpartition(":")
    if not sep or not host:
        raise UserError(f"--listen {url!r}: expected HOST:PORT after '{kind}:'")
    host = host.strip("[]")
    try:
        port = int(port_text)
    except ValueError:
        raise UserError(f"--listen {url!r}: port {port_text!r} is not a number") from None
    if not 0 <= port <= 65535 or (kind == "udpout" and port == 0):
        raise UserError(f"--listen {url!r}: port must be 1..65535")
    return ListenAddress(kind, host, port)


@dataclass(slots=True)
class RunnerStats:
    batches: int = 0
    packets_sent: int = 0
    packets_received: int = 0
    overruns: int = 0


class RealTimeRunner:
    """Advances an autopilot with the wall clock and moves bytes to and from one link."""

    def __init__(
        self,
        autopilot: MockAutopilot[Any],
        speed: float = 1.0,
        batch_s: float = DEFAULT_BATCH_S,
    ) -> None:
        if speed <= 0.0:
            raise UserError(f"--speed {speed}: expected a positive factor (1 = real time)")
        self.autopilot = autopilot
        self.speed = speed
        self.batch_s = batch_s
        self.stats = RunnerStats()
        self._sender: Callable[[bytes], None] | None = None
        self._wall0 = 0.0
        self._sim0 = autopilot.now
        self._loop: asyncio.AbstractEventLoop | None = None

    def attach(self, sender: Callable[[bytes], None] | None) -> None:
        """Where emitted packets go (None: dropped, as with no client connected)."""
        self._sender = sender

    def sim_time(self) -> float:
        if self._loop is None:
            return self.autopilot.now
        return self._sim0 + (self._loop.time() - self._wall0) * self.speed

    def on_bytes(self, data: bytes) -> None:
        self.stats.packets_received += 1
        self.autopilot.receive(data, max(self.sim_time(), self.autopilot.now))

    async def run(self, stop: asyncio.Event) -> None:
        loop = asyncio.get_running_loop()
        self._loop = loop
        self._wall0 = loop.time()
        self._sim0 = self.autopilot.now
        while not stop.is_set():
            target = self.sim_time()
            if target - self.autopilot.now > MAX_LAG_S * self.speed:
                self.stats.overruns += 1
                self._wall0 = loop.time()
                self._sim0 = self.autopilot.now
                target = self._sim0
            packets = self.autopilot.advance(target)
            self.stats.batches += 1
            sender = self._sender
            if sender is not None:
                for _, data in packets:
                    sender(data)
                self.stats.packets_sent += len(packets)
            with contextlib.suppress(TimeoutError):
                await asyncio.wait_for(stop.wait(), self.batch_s)


class _UdpProtocol(asyncio.DatagramProtocol):
    def __init__(self, runner: RealTimeRunner, remote: tuple[str, int] | None) -> None:
        self.runner = runner
        self.remote = remote
        self.transport: asyncio.DatagramTransport | None = None

    def connection_made(self, transport: asyncio.BaseTransport) -> None:
        self.transport = transport  # type: ignore[assignment]
        self.runner.attach(self.send)

    def datagram_received(self, data: bytes, addr: tuple[str, int]) -> None:
        self.remote = (addr[0], addr[1])  # answer whoever talks to us
        self.runner.on_bytes(data)

    def error_received(self, exc: Exception) -> None:
        pass  # ICMP port unreachable while no client listens: keep sending, as PX4 does

    def send(self, data: bytes) -> None:
        if self.transport is not None and self.remote is not None:
            self.transport.sendto(data, self.remote)


class _TcpServer:
    """One client at a time; a second connection is closed at once."""

    def __init__(self, runner: RealTimeRunner) -> None:
        self.runner = runner
        self.writer: asyncio.StreamWriter | None = None
        self.task: asyncio.Task[None] | None = None

    async def handle(self, reader: asyncio.StreamReader, writer: asyncio.StreamWriter) -> None:
        if self.writer is not None:
            writer.close()
            return
        sock = writer.get_extra_info("socket")
        if sock is not None:
            with contextlib.suppress(OSError):
                sock.setsockopt(socket.IPPROTO_TCP, socket.TCP_NODELAY, 1)
        self.writer = writer
        self.task = asyncio.current_task()
        self.runner.attach(self.send)
        try:
            while data := await reader.read(65536):
                self.runner.on_bytes(data)
        except (ConnectionError, OSError, asyncio.CancelledError):
            pass  # a cancelled handler ends quietly (asyncio.streams reports it otherwise)
        finally:
            self.runner.attach(None)
            self.writer = None
            writer.close()

    def send(self, data: bytes) -> None:
        writer = self.writer
        if writer is not None and not writer.is_closing():
            writer.write(data)

    async def close_client(self) -> None:
        if self.writer is not None:
            self.writer.close()
        if self.task is not None and not self.task.done():
            with contextlib.suppress(TimeoutError):
                await asyncio.wait_for(asyncio.shield(self.task), 1.0)


class SimServer:
    """A running real-time mock at one listen address: start, read ``address``, stop."""

    def __init__(
        self,
        autopilot: MockAutopilot[Any],
        listen: ListenAddress,
        speed: float = 1.0,
        local_port: int = 0,
        batch_s: float = DEFAULT_BATCH_S,
    ) -> None:
        self.listen = listen
        self.local_port = local_port
        self.runner = RealTimeRunner(autopilot, speed, batch_s)
        self.address: tuple[str, int] | None = None  # where the mock's socket is bound
        self._stop = asyncio.Event()
        self._closers: list[Callable[[], object]] = []
        self._tcp: _TcpServer | None = None
        self._task: asyncio.Task[None] | None = None
        self.serial_path: str | None = None  # the device a client opens (pty: the slave)

    async def start(self) -> None:
        loop = asyncio.get_running_loop()
        ep = self.listen
        try:
            if ep.kind in ("pty", "serial"):
                from mavdq.sim.serial_link import SerialLink

                if ep.kind == "pty":
                    line = SerialLink.open_pty(self.runner.on_bytes)
                else:
                    line = SerialLink.open_device(ep.host, ep.port, self.runner.on_bytes)
                self.serial_path = line.name
                self.runner.attach(line.send)
                self._closers.append(line.close)
            elif ep.kind == "tcp":
                self._tcp = _TcpServer(self.runner)
                server = await asyncio.start_server(self._tcp.handle, ep.host, ep.port)
                self.address = server.sockets[0].getsockname()[:2]
                self._closers.append(server.close)
            else:
                if ep.kind == "udpout":
                    local = (local_host_for(ep.host), self.local_port)
                    remote: tuple[str, int] | None = (ep.host, ep.port)
                    family = 0
                else:
                    # IPv4 first, as the client resolves the same name (resolve_udp)
                    family, bound = await resolve_udp(ep.host, ep.port)
                    local = (bound[0], bound[1])
                    remote = None
                transport, _ = await loop.create_datagram_endpoint(
                    lambda: _UdpProtocol(self.runner, remote), local_addr=local, family=family
                )
                self.address = transport.get_extra_info("sockname")[:2]
                self._closers.append(transport.close)
        except OSError as exc:
            raise UserError(f"cannot open {ep}: {exc.strerror or exc}") from None
        self._task = asyncio.create_task(self.runner.run(self._stop))

    def describe(self) -> str:
        ep = self.listen
        if ep.kind == "pty":
            return f"on serial {self.serial_path} (a pseudo-terminal; connect to it)"
        if ep.kind == "serial":
            return f"on serial {self.serial_path} at {ep.port} baud"
        bound = f"{self.address[0]}:{self.address[1]}" if self.address else "?"
        if ep.kind == "udpout":
            return f"sending to udp {ep.host}:{ep.port} from {bound}"
        if ep.kind == "udpin":
            return f"listening on udp {bound}"
        return f"listening on tcp {bound} (one client at a time)"

    async def stop(self) -> None:
        """Stop the clock and close the sockets; re-raises what stopped the runner early."""
        self._stop.set()
        try:
            if self._task is not None:
                await self._task
        finally:
            for close in self._closers:
                close()
            if self._tcp is not None:
                await self._tcp.close_client()

    async def wait(self) -> None:
        """Until the runner ends (only on stop, or when the autopilot raised)."""
        if self._task is not None:
            await asyncio.shield(self._task)
