"""Helpers for the preflight tests: ``mavdq sim`` and ``mavdq preflight`` as processes.

Every simulator is killed in its fixture's finalizer; every subprocess has a timeout.
The mock autopilot boots with a 1 s estimator (a copy of configs/mock-autopilot.yaml)
so each check finishes in seconds.
"""

from __future__ import annotations

import contextlib
import copy
import os
import re
import select
import socket
import subprocess
import sys
import threading
import time
import tty
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import yaml

REPO = Path(__file__).resolve().parents[2]
MOCK_AUTOPILOT = REPO / "configs" / "mock-autopilot.yaml"
SIM_START_TIMEOUT_S = 20.0
PREFLIGHT_TIMEOUT_S = 45.0
FAST_ESTIMATOR_S = 1.0


@dataclass
class Sim:
    proc: subprocess.Popen[str]
    url: str  # what preflight passes to --connect
    autopilot_config: dict[str, Any]


def free_udp_port() -> int:
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as sock:
        sock.bind(("127.0.0.1", 0))
        return int(sock.getsockname()[1])


def mock_config(**params: dict[str, int]) -> dict[str, Any]:
    """configs/mock-autopilot.yaml with a fast estimator and ``flavour={param: value}``."""
    data = copy.deepcopy(yaml.safe_load(MOCK_AUTOPILOT.read_text()))
    for flavour in ("px4", "ardupilot"):
        data[flavour]["estimator_ready_s"] = FAST_ESTIMATOR_S
    for flavour, values in params.items():
        for name, value in values.items():
            data[flavour]["params"][name]["value"] = value
    return data


def _first_line(proc: subprocess.Popen[str]) -> str:
    assert proc.stdout is not None
    ready, _, _ = select.select([proc.stdout], [], [], SIM_START_TIMEOUT_S)
    line = proc.stdout.readline() if ready else ""
    if not line:
        proc.kill()
        _, err = proc.communicate(timeout=10)
        raise AssertionError(f"mavdq sim did not start (rc={proc.returncode}): {err[-2000:]}")
    return line.strip()


def stop_sim(proc: subprocess.Popen[str]) -> None:
    if proc.poll() is None:
        proc.terminate()
        try:
            proc.communicate(timeout=10)
        except subprocess.TimeoutExpired:
            proc.kill()
            proc.communicate(timeout=10)


def start_sim(
    flavour: str, config: dict[str, Any], directory: Path, extra: tuple[str, ...] = ()
) -> Sim:
    path = directory / f"mock-autopilot-{flavour}-{time.monotonic_ns()}.yaml"
    path.write_text(yaml.safe_dump(config))
    if flavour == "px4":
        port = free_udp_port()
        listen, url = f"udpout:127.0.0.1:{port}", f"udpin:127.0.0.1:{port}"
    else:
        listen, url = "tcp:127.0.0.1:0", ""
    proc = subprocess.Popen(
        [
            sys.executable,
            "-m",
            "mavdq",
            "sim",
            "--autopilot",
            flavour,
            "--listen",
            listen,
            "--autopilot-config",
            str(path),
            *extra,
        ],
        cwd=REPO,
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
    )
    try:
        line = _first_line(proc)
        if flavour != "px4":
            match = re.search(r"listening on tcp 127\.0\.0\.1:(\d+)", line)
            assert match, line
            url = f"tcp:127.0.0.1:{match.group(1)}"
    except BaseException:
        stop_sim(proc)
        raise
    return Sim(proc, url, config)


def run_preflight(
    *args: str, timeout: float = PREFLIGHT_TIMEOUT_S
) -> subprocess.CompletedProcess[str]:
    return subprocess.run(
        [sys.executable, "-m", "mavdq", "preflight", *args],
        cwd=REPO,
        capture_output=True,
        text=True,
        timeout=timeout,
    )


class PtyTcpBridge:
    """A pseudo-terminal whose other end is relayed to a TCP MAVLink server: what a
    telemetry radio looks like to mavdq, with the mock autopilot behind it."""

    def __init__(self, port: int) -> None:
        self.master, self.slave = os.openpty()
        tty.setraw(self.slave)  # no echo before the client sets its own attributes
        os.set_blocking(self.master, False)
        self.path = os.ttyname(self.slave)
        self.sock = socket.create_connection(("127.0.0.1", port), timeout=5.0)
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._relay, name="pty-tcp bridge", daemon=True)
        self._thread.start()

    def _relay(self) -> None:
        while not self._stop.is_set():
            readable, _, _ = select.select([self.master, self.sock], [], [], 0.05)
            for source in readable:
                with contextlib.suppress(BlockingIOError, InterruptedError):
                    if source is self.sock:
                        data = self.sock.recv(65536)
                        if not data:
                            return
                        with contextlib.suppress(BlockingIOError):
                            os.write(self.master, data)  # a full pty drops, as a radio would
                    else:
                        try:
                            data = os.read(self.master, 65536)
                        except OSError:  # EIO: nobody holds the device open right now
                            time.sleep(0.01)
                            continue
                        self.sock.sendall(data)

    def close(self) -> None:
        self._stop.set()
        self._thread.join(timeout=5.0)
        self.sock.close()
        for fd in (self.master, self.slave):
            with contextlib.suppress(OSError):
                os.close(fd)
