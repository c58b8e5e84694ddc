"""Telemetry → setpoint latency seen from outside the client, on the wire.

The in-process figures (bench_service.py, the report's ``loop.latency_ms_*``) start
after the datagram was read and parsed and stop when the setpoint was handed to the
socket: they cannot see the event loop, the receive path before the parser, or work
done after the send that delays the next datagram. Here a relay between the mock
and the client timestamps every datagram as the kernel hands it over, so each client
is measured the same way, from the same place:

    mavdq sim --autopilot px4 ──udp──▶ relay ──udp──▶ client (udpin)
                               ◀──────       ◀──────

* latency = the moment the relay forwards an ATTITUDE to the client (clock read just
  before ``sendto``; on loopback ``sendto`` queues the datagram on the client's
  socket) → the kernel receive timestamp (``SO_TIMESTAMPNS``) of the next
  SET_ATTITUDE_TARGET from the client. Without kernel timestamps the relay reads
  ``time.time_ns`` right after ``recvmsg`` and says so.
* clients, one after another, each against a fresh ``mavdq sim`` (real time, UDP) for
  ``--seconds`` of steady hover: ``mavdq fly`` (pymavlink backend, a subprocess); a bare
  pymavlink loop that computes nothing (on each ATTITUDE a constant body-rate
  ``set_attitude_target_send``, type_mask 128); MAVSDK native (the attitude callback
  calls ``set_attitude_rate`` directly, on MAVSDK's thread); on request (``compute``)
  the bare loop plus mavdq's reference and controller, the floor for anything that
  computes what mavdq computes. The bare clients ask for ATTITUDE and
  LOCAL_POSITION_NED at the loop rate, as mavdq does, so every client receives the same
  traffic; they do not arm (the mock streams either way).
* the window: mavdq from take-off + settle (3 s after HEARTBEAT shows it armed), the
  bare clients from 2 s after their first answer; ``--seconds`` long. ``--rounds N``
  runs the clients in turn N times and pools the rounds: on a shared machine the load
  moves between runs, and the per-round ratios show how much.

What mavdq's share is made of, on a shared 2-core VM: every part of the tick runs 4-7
times slower than back to back, after the 10 ms the process slept (bench_controller.py's
``after idle``). Since the paper controller's rate tick and the geofence's check run
compiled (control/rate_kernel.py, service/fence_kernel.py), timed inside one hover at
100 Hz (p50, µs, two flights): decode 21-38, dispatch to the loop 11-16, state assembly
12-15, grid and mode checks 3-4, reference with the geofence 37-39, vehicle state 11,
controller 24-25 (75-83 before), message and encode 29-30, ``sendto`` 52-63. The bare loop
pays decode, encode and ``sendto`` too. Tried, and not worth their cost there: a warm-up
pass of the controller just before the tick (gone after 0.5 ms of sleep); spinning
instead of sleeping before it (slower); sampling the reference after the send, for the
next tick (no change); flight.csv and the tlog written only at the end (no change). The
whole control step after the send (a tick late: not an option, measured only to bound
it) was 1.03× the bare loop.

What the ATTITUDE waits for before mavdq reads it (timed per datagram inside one
real-time hover, p50): the mock sends LOCAL_POSITION_NED just before it (in 78 % of
the periods; ODOMETRY in 20 %), and mavdq's handling of that sample — decode 22 µs, the
state assembly with the estimate guard 50 µs, the link and rate watches 18 µs — is still
running when the ATTITUDE arrives, where the bare loop only decodes it. A throwaway
variant that only stored the position (no checks, no guard) measured 1.28× / 1.24× the
bare loop at p50 / p99 where the stock mavdq measured 1.59× / 1.53× in the same run (3
rounds × 15 s). Once a second HEARTBEAT (129 µs in mavdq: decode 31, the link watch 39,
the mode watch 15, the rate watch 11) and SYS_STATUS (55 µs) come between the two: 1 % of
the ATTITUDEs, which is where the p99 falls. At that phase mavdq's median was 0.42 ms against
0.30 ms at every other, the bare loop's 0.26 against 0.18. The lever left is the work per
received message, in the same order of size as the tick's own.

Since then the estimate guard runs compiled, its state as unboxed scalars
(service/estimate_kernel.py: 2.4 µs a sample through the state assembly instead of 7.0,
4.3 instead of 8.8 with PX4's look-back, warm), and a HEARTBEAT no longer makes and
cancels two timers in the link watch (41-46 µs instead of 64-69 for its whole handling,
in a harness with the flight's subscribers). Each against the code before it, in the same
run: the compiled guard 1.25× / 1.29× the bare loop against 1.48× / 1.54× (3 rounds ×
15 s); both 1.28× / 1.27× against 1.29× / 1.50× (6 × 10 s, a slower hour: the bare
loop's p50 0.35 ms). Two runs in between, with two more changes since left out, read the
other way at p50 (1.48× / 1.56× against 1.22× / 1.48×; 1.51× / 1.48× against 1.30× /
1.53×), and in the last run the same code moved between 1.00× and 1.69× from round to
round: a run of this benchmark does not resolve a change of 10 µs; a harness timing the
handling does.

Measured and left out: the tlog's received records held until the next send (the
position's handling 38.2-38.5 µs in the harness, against 37.5-38.9 without), an early
way out of the rate watch's per-message check (under 1 µs warm), and the state assembly
itself compiled (slower warm and the same after idle: a pymavlink message's fields are
read through Python either way). A handler's first datagram after the 10 ms idle costs
some 50 µs however little it does (1.6 µs warm): most of what is left is the machine
waking up, which the bare loop pays too.

Then the UDP transport: asyncio's datagram transport read one datagram per readiness
event, so the ATTITUDE queued behind a position waited for another round of the loop
(``select``, the event, the handle) before it was read. mavdq's own transport now reads
what is queued in the same event (link/transports/udp.py): the second datagram of a
burst waits 5.3 µs (p50; 9.3 at p99) after the first one's handler instead of 17.0 (48.3)
behind asyncio's, measured side by side (bench_udp_burst.py). On the wire, against
f5fa19d in the same run: 0.376 / 0.624 ms at p50 / p99 against 0.385 / 0.680 (4 rounds ×
15 s; 1.39× / 1.16× the bare loop against 1.42× / 1.26×), then 0.363 / 0.650 against
0.391 / 0.689 (6 × 10 s; 1.67× / 1.51× against 1.79× / 1.60×, the bare loop's p50 0.218
ms), the rounds between 1.15× and 2.36×: in the direction the harness says, and inside
the noise.

Run: ``python benchmarks/bench_wire_latency.py [--seconds 30] [--rounds 1]
[--clients mavdq bare mavsdk compute]``.
"""

from __future__ import annotations

import argparse
import contextlib
import json
import multiprocessing as mp
import os
import select
import socket
import struct
import subprocess
import sys
import tempfile
import time
from dataclasses import dataclass
from multiprocessing.connection import Connection
from pathlib import Path

import numpy as np

from mavdq.sim.process import free_port, start_sim, stop_sim

sys.path.insert(0, str(Path(__file__).resolve().parent))
from bench_service import _config, _mission  # benchmarks/ is not a package

REPO = Path(__file__).resolve().parent.parent
ATTITUDE = 30
LOCAL_POSITION_NED = 32
SET_ATTITUDE_TARGET = 82
HEARTBEAT = 0
ARMED_FLAG = 128  # MAV_MODE_FLAG_SAFETY_ARMED
SO_TIMESTAMPNS = getattr(socket, "SO_TIMESTAMPNS", 35)  # Linux asm-generic value
_TIMESPEC = struct.Struct("@qq")
TAKEOFF_S = 3.0
"""bench_service's mission: 2 s take-off, 1 s settle; the window starts after both"""
BARE_WARMUP_S = 2.0
CLIENTS = ("mavdq", "bare", "mavsdk", "compute")
DEFAULT_CLIENTS = ("mavdq", "bare", "mavsdk")
LABELS = {
    "mavdq": "mavdq fly (pymavlink)",
    "bare": "bare pymavlink loop",
    "mavsdk": "MAVSDK native",
    "compute": "bare + mavdq's control",
}


# --- MAVLink, just enough -------------------------------------------------------------


def frames(data: bytes) -> list[tuple[int, bytes]]:
    """(msgid, frame) of every MAVLink v2/v1 frame in a datagram; stops at garbage."""
    out = []
    i, n = 0, len(data)
    while i + 8 <= n:
        magic = data[i]
        if magic == 0xFD and i + 12 <= n:
            length = data[i + 1]
            signed = data[i + 2] & 0x01
            msgid = data[i + 7] | data[i + 8] << 8 | data[i + 9] << 16
            end = i + 12 + length + (13 if signed else 0)
            header = 10
        elif magic == 0xFE:
            length = data[i + 1]
            msgid = data[i + 5]
            end = i + 8 + length
            header = 6
        else:
            break
        out.append((msgid, data[i + header : end]))
        i = end
    return out


# --- the relay --------------------------------------------------------------------------


@dataclass
class RelayResult:
    attitude_ns: list[int]
    """per forwarded ATTITUDE: when it was forwarded (CLOCK_REALTIME ns)"""
    forward_ns: list[int]
    """per answered ATTITUDE (the newest one before each setpoint): when it was forwarded"""
    latency_ns: list[int]
    relay_ns: list[int]
    """per forwarded ATTITUDE: the relay's own time, kernel receipt → forwarded"""
    armed_at_ns: int | None
    unsolicited: int
    """setpoints with no ATTITUDE forwarded since the previous setpoint"""
    kernel_timestamps: bool


def _open(port: int) -> socket.socket:
    s = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    s.bind(("127.0.0.1", port))
    s.setblocking(False)
    with contextlib.suppress(OSError):  # no kernel stamps: _receive falls back
        s.setsockopt(socket.SOL_SOCKET, SO_TIMESTAMPNS, 1)
    return s


def _receive(s: socket.socket) -> tuple[bytes, tuple, int, bool] | None:
    """One datagram, its sender, its receive time (ns) and whether the kernel stamped it."""
    try:
        data, anc, _flags, addr = s.recvmsg(2048, socket.CMSG_SPACE(_TIMESPEC.size))
    except BlockingIOError:
        return None
    for level, kind, payload in anc:
        if level == socket.SOL_SOCKET and kind == SO_TIMESTAMPNS:
            sec, nsec = _TIMESPEC.unpack(payload[: _TIMESPEC.size])
            return data, addr, sec * 1_000_000_000 + nsec, True
    return data, addr, time.time_ns(), False


def relay(sim_port: int, client_port: int, stop: Connection) -> None:
    """Forward both ways until ``stop`` has something to read; send a RelayResult back."""
    sim_side = _open(sim_port)
    client_side = _open(0)
    client = ("127.0.0.1", client_port)
    sim_addr: tuple | None = None
    result = RelayResult([], [], [], [], None, 0, True)
    kernel = True
    pending: int | None = None  # forward time of the newest unanswered ATTITUDE
    answered_since = True
    poller = select.poll()
    for s in (sim_side, client_side):
        poller.register(s.fileno(), select.POLLIN)
    poller.register(stop.fileno(), select.POLLIN)
    while True:
        ready = {fd for fd, _ in poller.poll(1000)}
        if stop.fileno() in ready:
            break
        if sim_side.fileno() in ready:
            while (got := _receive(sim_side)) is not None:
                data, sim_addr, rx_ns, stamped = got
                kernel &= stamped
                ids = [msgid for msgid, _ in frames(data)]
                if HEARTBEAT in ids and result.armed_at_ns is None:
                    for msgid, frame in frames(data):
                        # HEARTBEAT payload: custom_mode u32, type, autopilot, base_mode
                        if msgid == HEARTBEAT and len(frame) > 6 and frame[6] & ARMED_FLAG:
                            result.armed_at_ns = rx_ns
                forward_ns = time.time_ns()
                client_side.sendto(data, client)
                if ATTITUDE in ids:
                    result.attitude_ns.append(forward_ns)
                    result.relay_ns.append(forward_ns - rx_ns)
                    pending = forward_ns
                    answered_since = False
        if client_side.fileno() in ready:
            while (got := _receive(client_side)) is not None:
                data, _addr, rx_ns, stamped = got
                kernel &= stamped
                if sim_addr is not None:
                    sim_side.sendto(data, sim_addr)
                if any(msgid == SET_ATTITUDE_TARGET for msgid, _ in frames(data)):
                    if pending is not None:
                        result.forward_ns.append(pending)
                        result.latency_ns.append(rx_ns - pending)
                        pending = None
                    elif answered_since:
                        result.unsolicited += 1
                    answered_since = True
    result.kernel_timestamps = kernel
    stop.send(result)
    sim_side.close()
    client_side.close()


# --- the bare clients (run as child processes: ``--client bare|mavsdk``) ----------------


def bare_client(url: str, rate: float, seconds: float) -> None:
    """pymavlink: on each ATTITUDE a constant body-rate setpoint, nothing else."""
    from pymavlink import mavutil

    conn = mavutil.mavlink_connection(url, source_system=255, source_component=190)
    conn.wait_heartbeat(timeout=10)
    for msgid in (ATTITUDE, LOCAL_POSITION_NED):
        conn.mav.command_long_send(
            conn.target_system,
            conn.target_component,
            mavutil.mavlink.MAV_CMD_SET_MESSAGE_INTERVAL,
            0,
            msgid,
            1e6 / rate,
            0,
            0,
            0,
            0,
            0,
        )
    mav = conn.mav
    system, component = conn.target_system, conn.target_component
    end = time.monotonic() + seconds
    next_heartbeat = 0.0
    while (now := time.monotonic()) < end:
        if now >= next_heartbeat:
            mav.heartbeat_send(
                mavutil.mavlink.MAV_TYPE_GCS, mavutil.mavlink.MAV_AUTOPILOT_INVALID, 0, 0, 0
            )
            next_heartbeat = now + 1.0
        msg = conn.recv_match(type="ATTITUDE", blocking=True, timeout=1.0)
        if msg is None:
            continue
        mav.set_attitude_target_send(
            0, system, component, 128, [1.0, 0.0, 0.0, 0.0], 0.0, 0.0, 0.0, 0.0
        )
    conn.close()


def compute_client(url: str, rate: float, seconds: float) -> None:
    """The bare loop plus what mavdq computes per tick: the mission's reference and the
    paper's controller (no link layer, no checks, no log). Not flown (it does not arm):
    the cost is the same on the ground. The floor for any client that computes it."""
    from pymavlink import mavutil

    from mavdq.config import load_controller_config
    from mavdq.control.decoupled import DecoupledController
    from mavdq.control.types import RateSetpoint, VehicleState
    from mavdq.mission import compile_mission, load_mission

    config = load_controller_config(REPO / "configs/x650.yaml")
    controller = DecoupledController(config)
    timeline = compile_mission(load_mission(REPO / "missions/hover.yaml"), (0.0, 0.0, 0.0), 0.0)
    sample = timeline.timeline.sample
    conn = mavutil.mavlink_connection(url, source_system=255, source_component=190)
    conn.wait_heartbeat(timeout=10)
    for msgid in (ATTITUDE, LOCAL_POSITION_NED):
        conn.mav.command_long_send(
            conn.target_system,
            conn.target_component,
            mavutil.mavlink.MAV_CMD_SET_MESSAGE_INTERVAL,
            0,
            msgid,
            1e6 / rate,
            0,
            0,
            0,
            0,
            0,
        )
    mav = conn.mav
    system, component = conn.target_system, conn.target_component
    position: tuple[float, ...] | None = None
    start = time.monotonic()
    end = start + seconds
    next_heartbeat = 0.0
    reset = False
    while (now := time.monotonic()) < end:
        if now >= next_heartbeat:
            mav.heartbeat_send(
                mavutil.mavlink.MAV_TYPE_GCS, mavutil.mavlink.MAV_AUTOPILOT_INVALID, 0, 0, 0
            )
            next_heartbeat = now + 1.0
        msg = conn.recv_match(type=["ATTITUDE", "LOCAL_POSITION_NED"], blocking=True, timeout=1)
        if msg is None:
            continue
        if msg.get_type() == "LOCAL_POSITION_NED":
            position = (msg.x, msg.y, msg.z, msg.vx, msg.vy, msg.vz)
            continue
        if position is None:
            continue
        state = VehicleState(
            position[:3],
            position[3:],
            (msg.roll, msg.pitch, msg.yaw),
            (msg.rollspeed, msg.pitchspeed, msg.yawspeed),
        )
        reference = sample(time.monotonic() - start)[1]
        if not reset:
            controller.reset(state, reference)
            reset = True
        setpoint = controller.update(state, reference)
        assert isinstance(setpoint, RateSetpoint)
        p, q, r = setpoint.body_rates
        mav.set_attitude_target_send(
            0, system, component, 128, [1.0, 0.0, 0.0, 0.0], p, q, r, setpoint.thrust
        )
    conn.close()


def mavsdk_client(url: str, rate: float, seconds: float) -> None:
    """MAVSDK native: the attitude callback calls ``set_attitude_rate`` on MAVSDK's thread."""
    from mavsdk import ComponentType, Configuration, ConnectionResult, Mavsdk
    from mavsdk.plugins.offboard import AttitudeRate, Offboard
    from mavsdk.plugins.telemetry import Telemetry

    from mavdq.link.mavsdk.vehicle import mavsdk_url

    sdk = Mavsdk(Configuration.create_with_component_type(ComponentType.GROUND_STATION))
    if sdk.add_any_connection(mavsdk_url(url)) != ConnectionResult.SUCCESS:
        raise SystemExit(f"mavsdk: cannot open {url}")
    system = None
    deadline = time.monotonic() + 15.0
    while system is None and time.monotonic() < deadline:
        system = next((s for s in sdk.get_systems() if s.has_autopilot()), None)
        time.sleep(0.05)
    if system is None:
        raise SystemExit("mavsdk: no autopilot heard")
    telemetry, offboard = Telemetry(system), Offboard(system)
    telemetry.set_rate_attitude_euler(rate)
    telemetry.set_rate_position_velocity_ned(rate)
    setpoint = AttitudeRate(0.0, 0.0, 0.0, 0.0)

    def on_attitude(_euler: object, _user_data: object) -> None:
        offboard.set_attitude_rate(setpoint)

    handle = telemetry.subscribe_attitude_euler(on_attitude)
    time.sleep(seconds)
    telemetry.unsubscribe_attitude_euler(handle)
    sdk.destroy()


# --- one measurement ----------------------------------------------------------------------


def _spawn_relay(client_port: int) -> tuple[mp.Process, Connection, int]:
    sim_port = free_port()
    here, there = mp.Pipe()
    proc = mp.get_context("fork").Process(
        target=relay, args=(sim_port, client_port, there), daemon=True
    )
    proc.start()
    time.sleep(0.2)  # bound before the sim sends
    return proc, here, sim_port


def _fly(mission: Path, port: int, tmp: Path) -> dict:
    report = tmp / f"report-{port}.json"
    proc = subprocess.run(
        [
            sys.executable,
            "-m",
            "mavdq",
            "fly",
            str(mission),
            "--connect",
            f"udpin:127.0.0.1:{port}",
            "--arm",
            "--quiet",
            "--report",
            str(report),
            "--log-dir",
            str(tmp / "flights"),
        ],
        capture_output=True,
        text=True,
        check=False,
        cwd=REPO,
    )
    if not report.exists():
        raise RuntimeError(f"mavdq fly failed: {proc.stderr.strip()[-600:]}")
    return json.loads(report.read_text())["loop"]


def measure(client: str, rate: float, seconds: float, tmp: Path) -> dict:
    """One client behind a fresh relay and a fresh sim; the relay's pairs in its window."""
    client_port = free_port()
    relay_proc, stop, sim_port = _spawn_relay(client_port)
    sim = start_sim("px4", f"udpout:127.0.0.1:{sim_port}", cwd=REPO)
    inside: dict = {}
    try:
        url = f"udpin:127.0.0.1:{client_port}"
        if client == "mavdq":
            mission = _mission(tmp, _config(tmp, rate), seconds + TAKEOFF_S + 2.0 + 3.0)
            inside = _fly(mission, client_port, tmp)
        else:
            run = seconds + BARE_WARMUP_S + 1.0
            args = ["--client", client, "--url", url, "--rate", str(rate), "--seconds", str(run)]
            # MAVSDK logs to stdout; the table is ours.
            subprocess.run(
                [sys.executable, __file__, *args],
                check=True,
                cwd=REPO,
                stdout=subprocess.DEVNULL,
            )
    finally:
        stop.send(None)
        result: RelayResult = stop.recv()
        relay_proc.join(5)
        stop_sim(sim)
    t = np.asarray(result.forward_ns, dtype=np.int64)
    lat = np.asarray(result.latency_ns, dtype=np.int64)
    if client == "mavdq":
        if result.armed_at_ns is None:
            raise RuntimeError("mavdq fly: the relay never saw the vehicle armed")
        start = result.armed_at_ns + int(TAKEOFF_S * 1e9)
    else:
        if not t.size:
            raise RuntimeError(f"{client}: no setpoint answered an ATTITUDE")
        start = int(t[0]) + int(BARE_WARMUP_S * 1e9)
    end = start + int(seconds * 1e9)
    window = (t >= start) & (t < end)
    forwarded = np.asarray(result.attitude_ns, dtype=np.int64)
    return {
        "ms": (lat[window] / 1e6).tolist(),
        "attitudes": int(((forwarded >= start) & (forwarded < end)).sum()),
        "unsolicited": result.unsolicited,
        "relay_us_p50": float(np.percentile(result.relay_ns, 50)) / 1e3,
        "kernel": result.kernel_timestamps,
        "inside": inside,
        "load": os.getloadavg()[0],
    }


def summary(runs: list[dict]) -> dict:
    """One client's rounds pooled: percentiles over every sample of every round."""
    ms = np.concatenate([np.asarray(r["ms"]) for r in runs])
    inside = [r["inside"] for r in runs if r["inside"]]
    return {
        "samples": int(ms.size),
        "p50": float(np.percentile(ms, 50)),
        "p90": float(np.percentile(ms, 90)),
        "p99": float(np.percentile(ms, 99)),
        "max": float(ms.max()),
        "answered": ms.size / max(1, sum(r["attitudes"] for r in runs)),
        "unsolicited": sum(r["unsolicited"] for r in runs),
        "inside_p50": float(np.median([i["latency_ms_p50"] for i in inside])) if inside else None,
        "inside_p99": float(np.median([i["latency_ms_p99"] for i in inside])) if inside else None,
        "round_p50": [float(np.percentile(r["ms"], 50)) for r in runs],
        "round_p99": [float(np.percentile(r["ms"], 99)) for r in runs],
    }


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--seconds", type=float, default=30.0)
    parser.add_argument("--rate", type=float, default=100.0, help="loop and stream rate, Hz")
    parser.add_argument(
        "--clients",
        nargs="+",
        choices=CLIENTS,
        default=list(DEFAULT_CLIENTS),
        help="compute: the bare loop plus mavdq's reference and controller, a floor",
    )
    parser.add_argument(
        "--rounds", type=int, default=1, help="run every client this often, in turn (pooled)"
    )
    parser.add_argument("--json", type=Path, help="also write the rows here")
    parser.add_argument("--client", choices=("bare", "mavsdk", "compute"), help=argparse.SUPPRESS)
    parser.add_argument("--url", help=argparse.SUPPRESS)
    args = parser.parse_args()
    if args.client == "bare":
        return bare_client(args.url, args.rate, args.seconds)
    if args.client == "mavsdk":
        return mavsdk_client(args.url, args.rate, args.seconds)
    if args.client == "compute":
        return compute_client(args.url, args.rate, args.seconds)

    runs: dict[str, list[dict]] = {client: [] for client in args.clients}
    with tempfile.TemporaryDirectory() as name:
        for round_ in range(args.rounds):
            for client in args.clients:
                runs[client].append(measure(client, args.rate, args.seconds, Path(name)))
                print(f"  done: round {round_ + 1} {LABELS[client]}", file=sys.stderr)
    rows = {client: summary(r) for client, r in runs.items()}
    kernel = all(r["kernel"] for rs in runs.values() for r in rs)
    stamp = "kernel SO_TIMESTAMPNS" if kernel else "time.time_ns() after recvmsg (no kernel stamps)"
    loads = [r["load"] for rs in runs.values() for r in rs]
    print(
        f"\ntelemetry → setpoint on the wire, mavdq sim px4 over loopback UDP, {args.rate:g} Hz, "
        f"{args.seconds:g} s of hover per client and round, {args.rounds} round(s), "
        "one client at a time"
    )
    print(
        "  outside: ATTITUDE forwarded by the relay → next SET_ATTITUDE_TARGET received by "
        f"the relay ({stamp})"
    )
    print(
        "  inside: mavdq's report loop.latency_ms_* (ATTITUDE handed to the control loop, "
        "after the socket read and parse → setpoint handed to the socket; whole flight)"
    )
    print(
        f"  1-min load average during the runs: {min(loads):.2f}..{max(loads):.2f} "
        f"({os.cpu_count()} cores, shared with others)"
    )
    base = rows.get("bare")
    print(
        f"\n{'client':<24}{'samples':>8}{'p50 ms':>8}{'p90 ms':>8}{'p99 ms':>8}{'max ms':>8}"
        f"{'×bare p50':>10}{'×bare p99':>10}{'ans. %':>7}{'unsol.':>7}  inside p50/p99 ms"
    )
    for client, r in rows.items():
        ratio50 = f"{r['p50'] / base['p50']:.2f}" if base else "-"
        ratio99 = f"{r['p99'] / base['p99']:.2f}" if base else "-"
        inner = f"{r['inside_p50']:.3f} / {r['inside_p99']:.3f}" if r["inside_p50"] else "-"
        print(
            f"{LABELS[client]:<24}{r['samples']:>8}{r['p50']:>8.3f}{r['p90']:>8.3f}"
            f"{r['p99']:>8.3f}{r['max']:>8.3f}{ratio50:>10}{ratio99:>10}"
            f"{100 * r['answered']:>7.1f}{r['unsolicited']:>7}  {inner}"
        )
    if base and args.rounds > 1:
        for client, r in rows.items():
            if client == "bare":
                continue
            per50 = " ".join(
                f"{a / b:.2f}" for a, b in zip(r["round_p50"], base["round_p50"], strict=True)
            )
            per99 = " ".join(
                f"{a / b:.2f}" for a, b in zip(r["round_p99"], base["round_p99"], strict=True)
            )
            print(f"  {LABELS[client]} ×bare per round: p50 {per50}; p99 {per99}")
    relay = max(r["relay_us_p50"] for rs in runs.values() for r in rs)
    print(
        f"\nrelay's own forward time (kernel receipt → forwarded), p50 ≤ {relay:.0f} µs, "
        "not part of the figures.\nans. % = ATTITUDEs answered before the next one arrived "
        "(the figures cover those); unsol. = setpoints with no ATTITUDE since the last one "
        "(late ticks, MAVSDK's resend)"
    )
    if args.json:
        args.json.write_text(json.dumps({"summary": rows, "runs": runs}))


if __name__ == "__main__":
    main()
