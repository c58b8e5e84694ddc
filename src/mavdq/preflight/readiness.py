"""Estimator converged and pre-arm checks passing, from SYS_STATUS and the estimator flags."""

from __future__ import annotations

import asyncio
import contextlib
from collections.abc import Callable
from dataclasses import dataclass, field

from mavdq.link.codec import mavlink
from mavdq.link.endpoint import MavlinkEndpoint, Message
from mavdq.link.errors import CommandRejected
from mavdq.link.profiles import AutopilotProfile
from mavdq.preflight.common import ask_for, enum_name, from_target
from mavdq.preflight.results import CheckResult
from mavdq.preflight.settings import PreflightSettings

Progress = Callable[[str], None]


# Estimator flags mavdq needs: attitude, velocity and a relative horizontal position plus
# a height (PX4 ESTIMATOR_STATUS, src/modules/mavlink/streams/ESTIMATOR_STATUS.hpp;
# ArduPilot EKF_STATUS_REPORT, libraries/AP_NavEKF3/AP_NavEKF3_Outputs.cpp send_status_report;
# both use the same bit values, common.xml ESTIMATOR_STATUS_FLAGS / ardupilotmega.xml
# EKF_STATUS_FLAGS).
_NEEDED_FLAGS = (
    mavlink.ESTIMATOR_ATTITUDE
    | mavlink.ESTIMATOR_VELOCITY_HORIZ
    | mavlink.ESTIMATOR_VELOCITY_VERT
    | mavlink.ESTIMATOR_POS_HORIZ_REL
)
_HEIGHT_FLAGS = mavlink.ESTIMATOR_POS_VERT_ABS | mavlink.ESTIMATOR_POS_VERT_AGL
_BAD_FLAGS = {
    "px4": mavlink.ESTIMATOR_GPS_GLITCH | mavlink.ESTIMATOR_ACCEL_ERROR,
    "ardupilot": mavlink.EKF_UNINITIALIZED | mavlink.EKF_GPS_GLITCHING,
}
_FLAGS_MESSAGE = {"px4": "ESTIMATOR_STATUS", "ardupilot": "EKF_STATUS_REPORT"}
_FLAGS_ENUM = {"px4": "ESTIMATOR_STATUS_FLAGS", "ardupilot": "EKF_STATUS_FLAGS"}
_BOOT_TIME = {  # DESIGN §7, as measured
    "px4": "PX4 SITL needs a few seconds after boot",
    "ardupilot": "ArduPilot SITL needs ~40 s after boot",
}


def estimator_flags_ok(flags: int, flavour: str) -> tuple[bool, str]:
    """(ok, why not) for an ESTIMATOR_STATUS / EKF_STATUS_REPORT ``flags`` word."""
    enum = _FLAGS_ENUM.get(flavour, "ESTIMATOR_STATUS_FLAGS")
    missing = [
        enum_name(enum, bit)
        for bit in (1 << i for i in range(16))
        if _NEEDED_FLAGS & bit and not flags & bit
    ]
    if not flags & _HEIGHT_FLAGS:
        missing.append("a height (POS_VERT_ABS or POS_VERT_AGL)")
    bad = flags & _BAD_FLAGS.get(flavour, 0)
    if missing:
        return False, "missing " + ", ".join(missing)
    if bad:
        names = [enum_name(enum, 1 << i) for i in range(16) if bad & (1 << i)]
        return False, "flagged " + ", ".join(names)
    return True, ""


_FLAVOUR_OF_FLAGS = {name: flavour for flavour, name in _FLAGS_MESSAGE.items()}


def flags_verdict(flags_msg: Message) -> tuple[bool, str]:
    """(ok, detail) of an ESTIMATOR_STATUS (PX4) or EKF_STATUS_REPORT (ArduPilot): the
    message, not the autopilot, says which flag set its bits mean."""
    name = flags_msg.get_type()
    flags = int(flags_msg.flags)
    ok, why = estimator_flags_ok(flags, _FLAVOUR_OF_FLAGS.get(name, "px4"))
    return ok, f"{name} flags 0x{flags:04x}" + (f": {why}" if why else "")


def prearm_verdict(sys_status: Message | None) -> tuple[bool | None, str]:
    """(True/False, detail), or (None, ...) when the autopilot runs no pre-arm checks.

    common.xml MAV_SYS_STATUS_PREARM_CHECK: "Pre-arm check status. Always healthy when
    armed." Its health bit is the verdict; the other two say whether there is one.
    ArduPilot (GCS_Common.cpp update_sensor_status_flags) sets it present always and
    enabled while any arming check is: present but not enabled is ARMING_CHECK 0, no
    verdict. PX4 (streams/SYS_STATUS.hpp) sets health alone, while it could arm in its
    current mode, never present or enabled: with neither set, health alone is the
    verdict (as MAVSDK's is_armable reads it).
    """
    if sys_status is None:
        return False, "no SYS_STATUS"
    bit = mavlink.MAV_SYS_STATUS_PREARM_CHECK
    present = sys_status.onboard_control_sensors_present & bit
    if present and not sys_status.onboard_control_sensors_enabled & bit:
        return None, "no pre-arm checks enabled (ArduPilot ARMING_CHECK 0)"
    if sys_status.onboard_control_sensors_health & bit:
        return True, "pre-arm checks pass"
    return False, "pre-arm checks fail"


PREARM_FAILING = "pre-arm checks fail (SYS_STATUS)"
""":func:`estimate_not_ready` when the estimate is valid and only the pre-arm bit fails"""


def estimate_not_ready(flags_msg: Message | None, sys_status: Message | None) -> str:
    """Why the estimate must not be flown on yet ("" when it may): the one rule ``fly``
    waits on and ``preflight`` judges by (:func:`flags_verdict`, :func:`prearm_verdict`).

    ``fly`` calls it with whatever has arrived; what has not arrived yet does not hold
    it up (its preflight asks for both and refuses without them).
    """
    if flags_msg is not None:
        ok, detail = flags_verdict(flags_msg)
        if not ok:
            return detail
    if sys_status is not None and prearm_verdict(sys_status)[0] is False:
        return PREARM_FAILING
    return ""


@dataclass
class _Readiness:
    sys_status: Message | None = None
    flags: Message | None = None
    flags_unsupported: bool = False
    prearm_texts: list[str] = field(default_factory=list)

    def update(self, msg: Message) -> None:
        kind = msg.get_type()
        if kind == "SYS_STATUS":
            self.sys_status = msg
        elif kind == "STATUSTEXT":
            text = str(msg.text).strip()
            if text.lower().startswith(("prearm", "arming denied", "preflight")):
                self.prearm_texts = [*self.prearm_texts[-2:], text]
        else:
            self.flags = msg

    def prearm(self) -> tuple[bool | None, str]:
        return prearm_verdict(self.sys_status)

    def estimator(self, flavour: str) -> tuple[bool, str]:
        if self.flags is not None:
            return flags_verdict(self.flags)
        if not self.flags_unsupported and flavour in _FLAGS_MESSAGE:
            return False, f"no {_FLAGS_MESSAGE[flavour]} yet"
        if self.sys_status is None:
            return False, "no SYS_STATUS and no estimator flags"
        # The autopilot refused to send its flags: judge by SYS_STATUS's AHRS health.
        bit = mavlink.MAV_SYS_STATUS_AHRS
        healthy = bool(self.sys_status.onboard_control_sensors_health & bit)
        return healthy, ("AHRS healthy" if healthy else "AHRS not healthy") + " (SYS_STATUS)"


async def check_readiness(
    endpoint: MavlinkEndpoint,
    profile: AutopilotProfile,
    settings: PreflightSettings,
    wait_s: float,
    progress: Progress | None = None,
) -> list[CheckResult]:
    """Estimator converged and pre-arm checks passing, waiting up to ``wait_s``.

    Asks for SYS_STATUS and the flavour's estimator flags with MAV_CMD_REQUEST_MESSAGE
    (ArduPilot streams nothing until asked; PX4 streams both at 1 Hz), each until it
    arrives or ``reply_timeout_s`` passes (:func:`~mavdq.preflight.common.ask_for`), then
    reads whatever arrives for ``poll_period_s``, and again until ready or ``wait_s`` is up.
    """
    target = endpoint.require_target()
    state = _Readiness()
    flags_name = _FLAGS_MESSAGE.get(profile.name)
    types = ("SYS_STATUS", "STATUSTEXT") + ((flags_name,) if flags_name else ())
    loop = asyncio.get_running_loop()
    start = loop.time()
    deadline = start + wait_s
    period = settings.poll_period_s

    def ready() -> bool:
        return state.estimator(profile.name)[0] and state.prearm()[0] is not False

    with endpoint.queue(*types, predicate=from_target(target)) as updates:
        while not ready():
            with contextlib.suppress(CommandRejected):  # judged below as "no SYS_STATUS"
                answer = (await ask_for(endpoint, profile, settings, "SYS_STATUS")).answer
                if answer is not None:
                    state.update(answer)
            if flags_name is not None and not state.flags_unsupported:
                try:
                    answer = (await ask_for(endpoint, profile, settings, flags_name)).answer
                except CommandRejected:
                    state.flags_unsupported = state.flags is None
                else:
                    if answer is not None:
                        state.update(answer)
            poll_end = loop.time() + period  # at least one period, even with wait_s = 0
            while not ready() and (remaining := poll_end - loop.time()) > 0:
                try:
                    state.update(await updates.get(remaining))
                except TimeoutError:
                    break
            if loop.time() >= deadline:
                break
            if progress is not None and not ready():
                waited = loop.time() - start
                progress(f"waiting for the estimator and pre-arm checks: {waited:.0f}/{wait_s:g} s")
    return _readiness_rows(state, profile, wait_s)


def _readiness_rows(
    state: _Readiness, profile: AutopilotProfile, wait_s: float
) -> list[CheckResult]:
    estimator_ok, estimator_detail = state.estimator(profile.name)
    if estimator_ok:
        estimator = CheckResult("estimator", True, estimator_detail)
    else:
        sitl = _BOOT_TIME.get(profile.name, "an autopilot needs some time after boot")
        estimator = CheckResult(
            "estimator",
            False,
            f"{estimator_detail} after {wait_s:g} s",
            f"wait for a position estimate ({sitl}; rerun with --wait 60), check GNSS / "
            "optical flow / motion capture feeding the estimator",
        )
    prearm_ok, prearm_detail = state.prearm()
    texts = "; ".join(state.prearm_texts)
    if prearm_ok is None:
        prearm = CheckResult("pre-arm checks", True, prearm_detail + " (not judged)")
    elif prearm_ok:
        prearm = CheckResult("pre-arm checks", True, prearm_detail)
    else:
        detail = prearm_detail + (f": {texts}" if texts else "")
        where = (
            "the 'PreArm:' STATUSTEXT messages (MAVProxy / Mission Planner / QGC)"
            if profile.name == "ardupilot"
            else "the arming check events in QGroundControl or `commander check` on the PX4 shell"
        )
        prearm = CheckResult(
            "pre-arm checks", False, detail, f"fix what the autopilot reports: see {where}"
        )
    return [estimator, prearm]
