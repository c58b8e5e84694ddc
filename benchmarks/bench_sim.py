"""Simulated seconds per wall second of the mock autopilot in lockstep (target: >= 100x).

Setup: PX4 face, 500 Hz physics (configs/mock-x650.yaml), ATTITUDE and LOCAL_POSITION_NED
at 100 Hz (SET_MESSAGE_INTERVAL), everything MAVLink on both sides: the mock encodes,
a second pymavlink parser decodes every packet as a client would (each delivered
datagram through ``parse_char``, as ``mavutil``'s ``recv_msg`` feeds it), and a small
hover loop on the client answers each ATTITUDE with a SET_ATTITUDE_TARGET (body rates +
thrust, type_mask 128), so 100 Hz of setpoints are decoded by the mock as well.

    python benchmarks/bench_sim.py [--seconds 60] [--scenario default] [--runs 5] [--profile]

Prints a table (median of ``--runs``, best in brackets); ``--profile`` adds where the
time goes (plant physics vs the MAVLink face). Every case runs twice, side by side: with
the physics kernel as installed (mypyc-compiled where the build could) and with its
source interpreted, the speed of a machine without a C compiler.
"""

from __future__ import annotations

import argparse
import cProfile
import pstats
import statistics
import time
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

from pymavlink.dialects.v20 import all as mavlink

from mavdq.sim.autopilot import create_autopilot, load_autopilot_config
from mavdq.sim.lockstep import LockstepMock
from mavdq.sim.physics import Plant, kernel_select, load_mock_config

CONFIGS = Path(__file__).resolve().parents[1] / "configs"
KERNELS: dict[str, Callable[..., None]] = {
    "installed": kernel_select.KERNEL.run_steps,
    "source": kernel_select.load_source().run_steps,
}

TELEMETRY_HZ = 100.0
QUIET = ("ATTITUDE_QUATERNION", "GLOBAL_POSITION_INT")  # PX4 defaults the spec run leaves out


@dataclass
class Result:
    label: str
    simulated_s: float
    wall_s: float
    packets_out: int
    packets_in: int
    height_m: float  # where the client's hover loop has the vehicle at the end


def _command(cli: mavlink.MAVLink, command: int, *params: float) -> bytes:
    p = [*params, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0][:7]
    return cli.command_long_encode(1, 1, command, 0, *p).pack(cli)


def run(seconds: float, scenario: str, default_streams: bool, kernel: str = "installed") -> Result:
    plant_cfg = load_mock_config(CONFIGS / "mock-x650.yaml", scenario)
    plant = Plant(plant_cfg, seed=1, kernel=KERNELS[kernel])
    autopilot_cfg = load_autopilot_config(CONFIGS / "mock-autopilot.yaml")
    autopilot = create_autopilot("px4", plant, autopilot_cfg)
    mock = LockstepMock(autopilot)
    cli = mavlink.MAVLink(None, srcSystem=255, srcComponent=190)
    cli.robust_parsing = True
    parse_char = cli.parse_char
    interval_us = 1e6 / TELEMETRY_HZ
    for name in ("ATTITUDE", "LOCAL_POSITION_NED"):
        msg_id = getattr(mavlink, f"MAVLINK_MSG_ID_{name}")
        mock.send(_command(cli, mavlink.MAV_CMD_SET_MESSAGE_INTERVAL, msg_id, interval_us))
    if not default_streams:
        for name in QUIET:
            msg_id = getattr(mavlink, f"MAVLINK_MSG_ID_{name}")
            mock.send(_command(cli, mavlink.MAV_CMD_SET_MESSAGE_INTERVAL, msg_id, -1))

    hover = autopilot.params.get("MPC_THR_HOVER")
    armed = offboard = False
    z = vz = 0.0
    packets_out = packets_in = 0
    start = mock.now
    t0 = time.perf_counter()
    while mock.now - start < seconds:
        item = mock.next_packet(mock.now + 0.05)
        if item is None:
            continue
        packets_out += 1
        msg = parse_char(item[1])
        while msg is not None:
            kind = msg.get_type()
            if kind == "LOCAL_POSITION_NED":
                z, vz = msg.z, msg.vz
            elif kind == "ATTITUDE":
                # hover at 2 m: a client-side PD on height (NED: height is -z, climbing
                # is vz < 0), P on attitude, as body rates
                thrust = hover + 0.08 * (2.0 + z) + 0.06 * vz
                rates = (-4.0 * msg.roll, -4.0 * msg.pitch, -1.0 * msg.yawspeed)
                mock.send(
                    cli.set_attitude_target_encode(
                        msg.time_boot_ms, 1, 1, 128, (1.0, 0.0, 0.0, 0.0), *rates, thrust
                    ).pack(cli)
                )
                packets_in += 1
            elif kind == "SYS_STATUS" and not armed:
                if msg.onboard_control_sensors_health & mavlink.MAV_SYS_STATUS_PREARM_CHECK:
                    mock.send(_command(cli, mavlink.MAV_CMD_COMPONENT_ARM_DISARM, 1))
            elif kind == "HEARTBEAT":
                armed = bool(msg.base_mode & mavlink.MAV_MODE_FLAG_SAFETY_ARMED)
                offboard = (msg.custom_mode >> 16) & 0xFF == 6
                if armed and not offboard:
                    mock.send(
                        _command(
                            cli,
                            mavlink.MAV_CMD_DO_SET_MODE,
                            mavlink.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED,
                            6,
                        )
                    )
            msg = parse_char(b"") if cli.buf_len() else None  # a datagram with two frames
    wall = time.perf_counter() - t0
    label = f"{scenario}, {'PX4 defaults +' if default_streams else 'only'} ATT+LPN, {kernel}"
    if not (armed and offboard):
        label += " (did not reach offboard!)"
    height = -autopilot.plant.true_state().position_ned[2]
    return Result(label, mock.now - start, wall, packets_out, packets_in, height)


def _profile(seconds: float, scenario: str) -> None:
    profiler = cProfile.Profile()
    profiler.enable()
    run(seconds, scenario, default_streams=False)
    profiler.disable()
    stats = pstats.Stats(profiler)
    table = stats.stats  # type: ignore[attr-defined]
    total = stats.total_tt  # type: ignore[attr-defined]

    def share(*parts: str) -> float:
        return sum(v[2] for k, v in table.items() if any(p in k[0] for p in parts)) / total

    physics = share("/sim/physics/")
    pymav = share("pymavlink")
    face = share("/sim/autopilot/", "/sim/lockstep")
    print(
        f"\nprofile (self time, {total:.2f} s total under cProfile): "
        f"physics {physics:.0%}, pymavlink encode+decode {pymav:.0%}, "
        f"MAVLink face + lockstep {face:.0%}, other {1 - (physics + pymav + face):.0%}"
    )
    stats.sort_stats("tottime").print_stats(12)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seconds", type=float, default=60.0)
    parser.add_argument("--scenario", default="default")
    parser.add_argument("--runs", type=int, default=5, help="runs per case; the median counts")
    parser.add_argument("--profile", action="store_true")
    args = parser.parse_args()

    cases = [(args.scenario, False), (args.scenario, True), ("calm", False)]
    print(f"median of {args.runs} runs (best in brackets): this machine is shared")
    print(f"installed kernel: {kernel_select.KERNEL_KIND}; source: interpreted")
    print(
        f"{'run':<46} {'sim s':>6} {'wall s':>14} {'x real':>13} "
        f"{'pkts out':>8} {'pkts in':>7} {'height':>6}"
    )
    for scenario, default_streams in cases:
        results: dict[str, list[Result]] = {kernel: [] for kernel in KERNELS}
        for _ in range(args.runs):  # the kernels alternate, so load changes hit both alike
            for kernel, runs in results.items():
                runs.append(run(args.seconds, scenario, default_streams, kernel))
        for runs in results.values():
            walls = [r.wall_s for r in runs]
            med, best = statistics.median(walls), min(walls)
            r = runs[0]
            wall = f"{med:.3f} ({best:.3f})"
            factor = f"{r.simulated_s / med:.1f} ({r.simulated_s / best:.1f})"
            print(
                f"{r.label:<46} {r.simulated_s:6.1f} {wall:>14} {factor:>13} "
                f"{r.packets_out:8d} {r.packets_in:7d} {r.height_m:5.2f}m"
            )
        flown = {(r.packets_out, r.packets_in, r.height_m) for rs in results.values() for r in rs}
        if len(flown) != 1:
            print("  !! the kernels flew differently: they must agree bit for bit")
    print("target: >= 100x real time (60 s simulated in <= 0.6 s) on one core")
    if args.profile:
        _profile(args.seconds, args.scenario)


if __name__ == "__main__":
    main()
